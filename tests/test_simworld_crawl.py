"""The model reproduces the prototype's key crawling observation (crawl-findings.md): with the
open-loop crawl pattern the hand lift in swing decides the direction."""

from __future__ import annotations

import numpy as np
import pytest

from bridges.sim.pybullet_world import SimWorld
from crawld.robots import NAO as robot
from crawld.tools.benches.sim import open_loop_crawl
from crawld.config import Config


def _crawl(elbow_lift: float, seconds: float = 10.0) -> tuple[np.ndarray, float]:
    w = SimWorld(Config(), seed=0)
    try:
        one, max_roll = np.ones(robot.n_joints), 0.0
        for q in open_loop_crawl(round(seconds * 100), 0.01, elbow_lift):
            w.apply(q, one)
            w.step(0.01)
            max_roll = max(max_roll, abs(w.sensors().imu_angle[0]))
        return w.torso_pose()[0], np.degrees(max_roll)
    finally:
        w.close()


@pytest.mark.slow
def test_open_loop_crawl_goes_forward_with_the_hand_lift_and_backward_without():
    lifted, roll = _crawl(0.9)
    assert lifted[0] > 0.5  # ~0.1 m/s forward, as the prototype measured
    assert abs(lifted[1]) < 0.5 * lifted[0]  # mostly straight ahead (open loop drifts a little)
    assert roll < 40.0 and lifted[2] > 0.1  # still on all fours
    dragged, _ = _crawl(0.0)
    assert dragged[0] < -0.1
