"""The simulated NAO at rest in the crawl posture: stance (both engines), IMU in the torso frame,
contacts."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from bridges.sim.bridge import make_world
from bridges.sim.pybullet_world import SimWorld, crawl_posture_vector
from crawld.robots import NAO as robot
from crawld.config import Config
from crawld.robots.nao.posture import CRAWL_LEFT, HEAD
from crawld.link.protocol import CONTACT_BITS

ALL_FOURS = {"LHand", "RHand", "LKnee", "RKnee"}


def _contact_names(bits: int) -> set[str]:
    return {name for i, name in enumerate(CONTACT_BITS) if bits >> i & 1}


@pytest.fixture(scope="module")
def world():
    w = SimWorld(Config(), seed=0)
    yield w
    w.close()


def test_crawl_posture_vector_mirrors_the_left_side_through_the_robot_table():
    q = crawl_posture_vector()
    assert q.shape == (robot.n_joints,)
    for name, value in {**{"L" + k: v for k, v in CRAWL_LEFT.items()}, **HEAD}.items():
        assert q[robot.index[name]] == pytest.approx(value)
    assert q[robot.index["RHipRoll"]] == -CRAWL_LEFT["HipRoll"]
    assert q[robot.index["RElbowRoll"]] == -CRAWL_LEFT["ElbowRoll"]
    assert q[robot.index["RHipPitch"]] == CRAWL_LEFT["HipPitch"]
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_crawl_posture_holds_for_10_s_on_hands_and_knees_only(engine):
    w = make_world(engine, Config(), seed=1)
    try:
        start, _ = w.torso_pose()
        q, one = crawl_posture_vector(), np.ones(robot.n_joints)
        max_roll = 0.0
        for _ in range(1000):
            w.apply(q, one)
            w.step(0.01)
            s = w.sensors()
            max_roll = max(max_roll, abs(s.imu_angle[0]))
            assert _contact_names(s.contacts) <= ALL_FOURS, _contact_names(s.contacts)
        end, _ = w.torso_pose()
        assert w.sim_time == pytest.approx(10.0)
        assert math.degrees(max_roll) < 2.0
        assert np.linalg.norm((end - start)[:2]) < 0.02
        assert _contact_names(s.contacts) == ALL_FOURS
        assert {n.lower() for n in w.contact_links()} == {"l_wrist", "r_wrist", "ltibia", "rtibia"}
    finally:
        w.close()


def test_imu_angles_are_the_torso_frame_read_from_the_joint_positions(world):
    """The torso's axes from its joints (hips → shoulders = z, right → left shoulder = y), not
    PyBullet's inertial frame, which is tilted a few degrees off it."""
    s = world.sensors()
    c, body = world.client, world.body
    names = [p.getJointInfo(body, j, physicsClientId=c)[1].decode() for j in range(24)]
    at = {n: np.array(p.getLinkState(body, j, computeForwardKinematics=True,
                                     physicsClientId=c)[4]) for j, n in enumerate(names)}
    z = (at["LShoulderPitch"] + at["RShoulderPitch"] - at["LHipYawPitch"] - at["RHipYawPitch"]) / 2
    y = at["LShoulderPitch"] - at["RShoulderPitch"]
    z, y = z / np.linalg.norm(z), y / np.linalg.norm(y)
    frame = np.column_stack([np.cross(y, z), y, z])
    imu = np.array(p.getMatrixFromQuaternion(p.getQuaternionFromEuler(s.imu_angle))).reshape(3, 3)
    assert np.allclose(imu, frame, atol=1e-6)
    # the torso rests nose-up: its long axis ~30° above the horizontal, i.e. AngleY ≈ 60°
    nose_up = 90.0 - math.degrees(s.imu_angle[1])
    assert 20.0 < nose_up < 40.0
    assert abs(math.degrees(s.imu_angle[0])) < 1.0
    # the reported pose is that same torso frame: the hips sit 85 mm below its origin
    hips = (at["LHipYawPitch"] + at["RHipYawPitch"]) / 2
    assert np.allclose(s.pose[:3], hips + 0.085 * z, atol=1e-6)


def test_accelerometer_reads_gravity_up_in_the_torso_frame_and_gyro_zero_at_rest(world):
    s = world.sensors()
    rot = np.array(p.getMatrixFromQuaternion(s.pose[3:])).reshape(3, 3)
    assert np.allclose(s.acc, rot.T @ [0, 0, 9.81], atol=0.05)
    assert np.linalg.norm(s.gyro) < 0.01
    assert s.pose_valid and s.seq == 0 and s.stamp_ns == 0 and s.ack == 0
