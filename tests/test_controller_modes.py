"""The controller's state machine and safety limits, tick by tick, without any I/O."""

import math

import numpy as np
import pytest

from crawld.robots import NAO as robot
from crawld.core import safety
from crawld.daemon.commands import CommandError
from crawld.config import Config
from crawld.daemon.controller import Controller
from crawld.link.protocol import Sensor

DT = 0.01


def sample(q=None, roll=0.0, pitch=0.5, stiffness=1.0, contacts=0b1111, gyro=(0.0, 0.0, 0.0)
           ) -> Sensor:
    q = robot.crawl() if q is None else q
    n = robot.n_joints
    return Sensor(seq=1, stamp_ns=0, sim_time=0.0, ack=0, q=np.array(q, float), dq=np.zeros(n),
                  stiffness=np.full(n, stiffness), imu_angle=np.array([roll, pitch, 0.0]),
                  gyro=np.array(gyro, float), acc=np.array([0, 0, 9.81]), contacts=contacts)


def run(c: Controller, seconds: float, s: Sensor | None = None, follow: bool = True):
    """Tick for `seconds`; with follow, the 'robot' tracks the targets perfectly."""
    s = s or sample()
    out = []
    for _ in range(int(round(seconds / DT))):
        q, st = c.update(s, DT)
        out.append(q.copy())
        if follow:
            s = sample(q, s.imu_angle[0], s.imu_angle[1])
    return np.array(out), s


def crawling(cfg=None) -> tuple[Controller, Sensor]:
    c = Controller(cfg or Config(), np.random.default_rng(1))
    c.update(sample(), DT)
    c.command("mode", "start")
    _, s = run(c, c.cfg.daemon.posture_s + 0.05)
    assert c.mode == "crawling"
    return c, s


def test_idle_holds_the_measured_joints_and_stiffness():
    c = Controller(Config())
    q0 = robot.crawl() + 0.05
    q, st = c.update(sample(q0, stiffness=0.0), DT)
    assert c.mode == "idle"
    np.testing.assert_allclose(q, robot.clip(q0))
    assert np.all(st == 0.0)


def test_start_interpolates_to_the_crawl_posture_then_crawls():
    c = Controller(Config())
    q_belly = robot.crawl().copy()
    q_belly[robot.index["LHipPitch"]] += 0.4
    c.update(sample(q_belly, stiffness=0.0), DT)
    c.command("mode", "start")
    assert c.mode == "posture"
    qs, _ = run(c, 1.0)
    hp = qs[:, robot.index["LHipPitch"]]
    assert hp[0] > hp[-1] > robot.crawl()[robot.index["LHipPitch"]]  # on its way, not jumped
    run(c, c.cfg.daemon.posture_s + c.cfg.imu.calibrate_s)
    assert c.mode == "crawling"


def test_the_reached_posture_is_held_until_the_gyro_bias_is_learned_then_the_crawl_starts():
    c = Controller(Config())
    bias = np.array([0.004, -0.003, 0.006])  # rad/s
    q_off = robot.crawl().copy()
    q_off[robot.index["RShoulderPitch"]] -= 0.3
    c.update(sample(q_off, gyro=bias), DT)
    c.command("mode", "start")
    # while the posture plays the torso turns for real: nothing of that is taken for bias
    run_gyro = lambda sec: [c.update(sample(c.q_cmd, gyro=bias), DT) for _ in range(round(sec / DT))]
    run_gyro(c.cfg.daemon.posture_s + 0.1)
    assert c.mode == "posture" and c.estimator.still_s < 0.5  # the last, slowest steps only
    run_gyro(c.cfg.imu.calibrate_s - 0.6)
    assert c.mode == "posture"  # held still, learning
    run_gyro(0.6)
    assert c.mode == "crawling"
    np.testing.assert_allclose(c.estimator.bias, bias, atol=1e-6)


def test_crawling_oscillates_the_main_joints_around_the_posture():
    c, s = crawling()
    qs, _ = run(c, 10.0, s)
    for j in ("LShoulderPitch", "RHipPitch"):
        i = robot.index[j]
        assert np.ptp(qs[-300:, i]) > 0.1, j
        assert abs(np.mean(qs[-300:, i]) - robot.crawl()[i]) < 0.1


@pytest.mark.parametrize("field, before, after", [("speed", 0.5, 2.0), ("turn", -1.0, 1.0),
                                                  ("gait", "crawl", "bound")])
def test_steps_in_commands_never_move_a_target_more_than_the_slew_limit(field, before, after):
    c, s = crawling()
    c.command(field, before)
    qs1, s = run(c, 5.0, s)
    c.command(field, after)
    qs2, _ = run(c, 5.0, s)
    qs = np.vstack([qs1, qs2])
    step = np.abs(np.diff(qs, axis=0))
    limit = safety.slew_step(robot, DT, c.cfg.safety.slew_scale)
    assert np.all(step <= limit + 1e-12)
    assert np.all(qs >= robot.lower) and np.all(qs <= robot.upper)


def test_speed_and_turn_are_ramped_not_stepped():
    c, s = crawling()
    c.command("speed", 2.0)
    run(c, 0.1, s)
    assert c.speed < 2.0 and c.speed_cmd == 2.0


def test_refused_mode_change_leaves_everything_as_it_was():
    c = Controller(Config())
    with pytest.raises(CommandError, match="no sensor sample"):
        c.command("mode", "start")
    assert c.mode == "idle"


def test_fall_faults_stops_the_cpg_and_relaxes_and_start_is_refused_until_upright():
    c, s = crawling()
    tipped = sample(s.q, roll=math.radians(60))
    c.update(tipped, DT)
    assert (c.mode, c.fault) == ("fault", "fallen")
    x_before = c.cpg.x.copy()
    qs, _ = run(c, 2.0, tipped, follow=False)
    np.testing.assert_array_equal(c.cpg.x, x_before)  # CPG stopped
    assert np.all(c.stiff_cmd == 0.0)  # held, then relaxed
    with pytest.raises(CommandError, match="not back in posture"):
        c.command("mode", "start")
    assert c.mode == "fault"
    c.update(sample(s.q), DT)  # put back on hands and knees
    c.command("mode", "start")
    assert c.mode == "posture"


def test_bridge_loss_faults_and_start_is_refused_until_samples_return():
    c, s = crawling()
    c.sensor_lost()
    assert (c.mode, c.fault) == ("fault", "bridge lost")
    with pytest.raises(CommandError, match="bridge lost"):
        c.command("mode", "start")
    assert c.mode == "fault"
    c.update(s, DT)  # bridge back
    assert c.mode == "fault"  # no automatic restart
    c.command("mode", "start")
    assert c.mode == "posture"


def test_idle_follows_a_limp_robot_moved_by_hand_but_holds_a_stiff_one():
    c = Controller(Config())
    q0 = robot.crawl()
    c.update(sample(q0, stiffness=0.0), DT)
    moved = q0.copy()
    moved[robot.index["LShoulderPitch"]] += 0.3
    q, _ = c.update(sample(moved, stiffness=0.0), DT)
    assert q[robot.index["LShoulderPitch"]] > q0[robot.index["LShoulderPitch"]] + 0.05
    c2 = Controller(Config())
    c2.update(sample(q0, stiffness=1.0), DT)
    q, _ = c2.update(sample(moved, stiffness=1.0), DT)
    np.testing.assert_allclose(q, q0)
