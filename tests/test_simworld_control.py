"""Commands into the simulated NAO, in both engines (PyBullet, MuJoCo) through the one World
interface: stiffness, limits, the shared hip motor, pushes, determinism, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from bridges.sim.bridge import make_world
from bridges.sim.world import World, crawl_posture_vector
from crawld.robots import NAO as robot
from crawld.config import Config

ONE = np.ones(robot.n_joints)
I = robot.index


ENGINES = pytest.mark.parametrize("engine", ["pybullet", "mujoco"])


@pytest.fixture(scope="module", params=["pybullet", "mujoco"])
def world(request):
    w = make_world(request.param, Config(), seed=0)
    yield w
    w.close()


def _hold(w: World, q, stiffness, seconds: float, speed_limit=None):
    for _ in range(round(seconds * 100)):
        w.apply(q, stiffness, speed_limit)
        w.step(0.01)
    return w.sensors()


def test_stiffness_zero_lets_the_robot_collapse_and_stiffness_one_holds_it(world):
    world.reset()
    z0 = world.torso_pose()[0][2]
    _hold(world, crawl_posture_vector(), ONE, 1.0)
    assert abs(world.torso_pose()[0][2] - z0) < 0.003
    s = _hold(world, crawl_posture_vector(), np.zeros(robot.n_joints), 1.5)
    assert world.torso_pose()[0][2] < z0 - 0.04
    assert np.all(s.stiffness == 0)


def test_out_of_range_targets_stop_at_the_joint_limits(world):
    world.reset()
    q = crawl_posture_vector()
    wild = {"HeadYaw": 5.0, "HeadPitch": -3.0, "LWristYaw": -9.0, "RElbowYaw": 4.0}
    for name, v in wild.items():
        q[I[name]] = v
    s = _hold(world, q, ONE, 1.0)
    for name, v in wild.items():
        limit = robot.upper[I[name]] if v > 0 else robot.lower[I[name]]
        assert abs(s.q[I[name]] - limit) < 1e-3, name


def test_right_hip_yaw_pitch_follows_the_left_as_on_the_single_motor(world):
    world.reset()
    q = crawl_posture_vector()
    q[I["LHipYawPitch"]], q[I["RHipYawPitch"]] = -0.3, 0.3
    s = _hold(world, q, ONE, 1.0)
    assert s.q[I["LHipYawPitch"]] == pytest.approx(-0.3, abs=0.01)
    assert s.q[I["RHipYawPitch"]] == pytest.approx(-0.3, abs=0.01)


def test_speed_limit_caps_joint_speed_over_simulated_time_not_per_call(world):
    q = crawl_posture_vector()
    q[I["HeadYaw"]] = 1.0
    cap = 0.1 * robot.velocity[I["HeadYaw"]] * 0.1  # 10 % of max speed for 0.1 s
    world.reset()
    ten_calls = _hold(world, q, ONE, 0.1, speed_limit=0.1).q[I["HeadYaw"]]
    world.reset()
    for _ in range(2):  # two calls of 50 ms each cover the same simulated time
        world.apply(q, ONE, 0.1)
        world.step(0.05)
    two_calls = world.sensors().q[I["HeadYaw"]]
    assert 0.5 * cap < ten_calls <= cap + 1e-3
    assert 0.5 * cap < two_calls <= cap + 1e-3
    world.reset()
    assert _hold(world, q, ONE, 0.1).q[I["HeadYaw"]] > 5 * cap  # no limit: full speed


def test_push_moves_the_torso_in_the_direction_of_the_force(world):
    world.reset()
    start = world.torso_pose()[0]
    world.push([0.0, 40.0, 0.0], 0.3)
    _hold(world, crawl_posture_vector(), ONE, 1.0)
    moved = world.torso_pose()[0] - start
    assert moved[1] > 0.01 and abs(moved[1]) > abs(moved[0])


def _run(w: World) -> list[np.ndarray]:
    """A command sequence with a sinusoid, a push and stiffness changes; all sensor fields."""
    out, base = [], crawl_posture_vector()
    for k in range(150):
        q = base.copy()
        q[I["LShoulderPitch"]] += 0.2 * np.sin(0.1 * k)
        q[I["RHipPitch"]] += 0.2 * np.cos(0.1 * k)
        stiffness = ONE * (0.6 if 50 <= k < 70 else 1.0)
        if k == 80:
            w.push([5.0, -8.0, 0.0], 0.1)
        w.apply(q, stiffness, 0.8 if k > 100 else None)
        w.step(0.01)
        s = w.sensors()
        out.append(np.concatenate([s.q, s.dq, s.stiffness, s.imu_angle, s.gyro, s.acc, s.pose,
                                   [s.contacts, s.sim_time]]))
    return out


@ENGINES
def test_same_seed_and_commands_give_bit_identical_sensors_also_after_reset(engine):
    a, b = make_world(engine, Config(), seed=7), make_world(engine, Config(), seed=7)
    try:
        first, second = _run(a), _run(b)
        a.reset()
        again = _run(a)
        for x, y, z in zip(first, second, again):
            assert np.array_equal(x, y) and np.array_equal(x, z)
        a.reset(seed=8)
        assert not np.array_equal(_run(a)[-1], first[-1])
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("call, field", [
    (lambda w: w.apply(np.zeros(25), ONE), "q_target"),
    (lambda w: w.apply(np.full(robot.n_joints, np.nan), ONE), "q_target"),
    (lambda w: w.apply(np.full(robot.n_joints, -np.inf), ONE), "q_target"),
    (lambda w: w.apply(crawl_posture_vector(), ONE * 1.5), "stiffness"),
    # the bytes of an accepted stiffness, in the wrong shape; NaN after an accepted one
    (lambda w: (w.apply(crawl_posture_vector(), ONE), w.apply(crawl_posture_vector(),
                                                              ONE.reshape(2, 13))), "stiffness"),
    (lambda w: (w.apply(crawl_posture_vector(), ONE), w.apply(crawl_posture_vector(),
                                                              ONE * np.nan)), "stiffness"),
    (lambda w: w.apply(crawl_posture_vector(), ONE, 0.0), "speed_limit"),
    (lambda w: w.push([1.0, 2.0], 0.1), "force"),
    (lambda w: w.step(-1.0), "seconds"),
    (lambda w: w.reset(seed=-3), "seed"),
])
def test_bad_input_is_refused_with_the_field_named(world, call, field):
    with pytest.raises(ValueError, match=field):
        call(world)


def test_mujoco_servo_force_range_follows_stiffness_changes_and_reset():
    """apply() sends the stiffness only when it changed: a change, a repeat and a reset."""
    w = make_world("mujoco", Config(), seed=0)
    try:
        full = w.model.actuator_forcerange.copy()
        q = crawl_posture_vector()
        for s, expected in ((0.5, 0.5), (0.5, 0.5), (1.0, 1.0), (0.25, 0.25)):
            w.apply(q, ONE * s)
            w.step(0.01)
            assert np.array_equal(w.model.actuator_forcerange, full * expected)
        w.reset()
        assert np.array_equal(w.model.actuator_forcerange, full)
    finally:
        w.close()


def test_mujoco_torso_velocity_is_mj_object_velocity_bit_for_bit():
    """MjWorld computes the torso origin's velocity from cvel itself (the call costs more than
    the maths): it must stay what mj_objectVelocity returns, through a push and a crawl."""
    import mujoco

    from bridges.sim.world import imu_velocity

    w = make_world("mujoco", Config(), seed=0)
    try:
        vel, base = np.zeros(6), crawl_posture_vector()
        for k in range(60):
            if k == 20:
                w.push([20.0, -10.0, 5.0], 0.1)
            q = base.copy()
            q[I["LShoulderPitch"]] += 0.2 * np.sin(0.2 * k)
            w.apply(q, ONE)
            w.step(0.01)
            pos, _, r, v = w._base_state()
            mujoco.mj_objectVelocity(w.model, w.data, mujoco.mjtObj.mjOBJ_XBODY, 1, vel, 0)
            assert v == imu_velocity(pos, r, pos, vel[3:].tolist(), vel[:3].tolist(), w.imu_offset)
    finally:
        w.close()
