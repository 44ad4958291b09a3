"""`start` from lying prone gets the PyBullet NAO back onto hands and knees: the controller ticked
in-process against the sim world (no transport; the realtime path is
tests/reliability/test_rest.py)."""

from __future__ import annotations

import numpy as np
import pytest

from bridges.sim.pybullet_world import SimWorld
from crawld.robots import NAO as robot
from crawld.core import safety
from crawld.config import Config
from crawld.daemon.controller import Controller

DT = 0.01
ARMS = [robot.index[n] for n in ("LShoulderPitch", "RShoulderPitch")]


@pytest.mark.slow
def test_getting_up_the_arms_swing_free_of_the_floor_and_the_chest_comes_up():
    # seed 2 after 8 s of crawling is a prone state where a hand swept forward from beside the
    # belly stuck on the floor: the chest never came up and the crawl's pitch limit was a fall
    cfg = Config()
    world = SimWorld(cfg, seed=2)
    ctl = Controller(cfg, np.random.default_rng(2))
    phase, t0, lag, pitch = "crawl", 0.0, 0.0, []
    try:
        for i in range(int(45 / DT)):
            s = world.sensors()
            q, stiffness = ctl.update(s, DT)
            if i == 0:
                ctl.command("mode", "start")
            if phase == "crawl" and ctl.mode == "crawling" and s.sim_time > 8.0:
                ctl.command("mode", "rest")
                phase = "rest"
            elif phase == "rest" and ctl.rested:
                ctl.command("mode", "start")
                phase, t0 = "getup", s.sim_time
            elif phase == "getup":
                lag = max(lag, float(np.max(np.abs(s.q[ARMS] - ctl.q_cmd[ARMS]))))
                if ctl.mode == "crawling":
                    pitch.append(safety.tilts(s.imu_angle)[1])
                    if s.sim_time > t0 + cfg.daemon.getup_s + 3:
                        break
            assert ctl.mode != "fault", (phase, ctl.fault)
            world.apply(q, stiffness)
            world.step(DT)
    finally:
        world.close()
    assert phase == "getup" and pitch, "never got up"
    assert lag < 0.8  # the arm follows its keyframes: no hand held by the floor
    assert max(pitch[-100:]) < 68.0  # on hands and knees (57° crawling), not still prone
