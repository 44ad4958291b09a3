"""Closed-form NAO chain (crawld.robots.nao.kinematics) against the published offsets and PyBullet's URDF."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from crawld.robots.nao import kinematics as kin
from crawld.robots import NAO as robot

FK_POINTS = ("Head", "LShoulder", "LElbow", "LWrist", "LHip", "LKnee", "LAnkle",
             "RShoulder", "RElbow", "RWrist", "RHip", "RKnee", "RAnkle")


def _pose(pos, orn) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    m[:3, 3] = pos
    return m


@pytest.fixture(scope="module")
def bullet():
    cid = p.connect(p.DIRECT)
    body = p.loadURDF(robot.urdf, [0.3, -0.2, 0.5], p.getQuaternionFromEuler((0.2, -0.4, 1.0)),
                      flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    yield cid, body
    p.disconnect(cid)


def _bullet_frames(cid, body, q) -> dict[str, np.ndarray]:
    """Torso-frame joint frames as PyBullet places them (URDF link frames, not inertial)."""
    n = p.getNumJoints(body, physicsClientId=cid)
    names = [p.getJointInfo(body, j, physicsClientId=cid)[1].decode() for j in range(n)]
    for j, name in enumerate(names):
        p.resetJointState(body, j, float(q[robot.index[name]]), physicsClientId=cid)
    com, orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
    info = p.getDynamicsInfo(body, -1, physicsClientId=cid)
    torso = _pose(*p.multiplyTransforms(com, orn, *p.invertTransform(info[3], info[4])))
    states = p.getLinkStates(body, list(range(n)), computeForwardKinematics=True,
                             physicsClientId=cid)
    return {name: np.linalg.inv(torso) @ _pose(s[4], s[5]) for name, s in zip(names, states)}


def test_joint_frames_match_pybullet_within_1mm_for_20_random_configurations(bullet):
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(robot.lower, robot.upper)
        ours = kin.joint_frames(q)
        theirs = _bullet_frames(*bullet, q)
        for point in FK_POINTS:
            joint = kin.POINTS[point]
            err = np.linalg.norm(ours[joint][:3, 3] - theirs[joint][:3, 3])
            assert err < 1e-3, f"{point}: {err * 1000:.3f} mm"
        for joint in ours:  # orientations too: a wrong axis sign would show here
            assert np.allclose(ours[joint][:3, :3], theirs[joint][:3, :3], atol=1e-6), joint


def test_standing_zero_posture_puts_joints_at_the_published_link_offsets():
    pts = kin.points(np.zeros(robot.n_joints))
    mm = {k: np.round(v * 1000, 2) for k, v in pts.items()}
    assert mm["Head"].tolist() == [0, 0, 126.5]
    assert mm["LShoulder"].tolist() == [0, 98, 100]
    assert mm["LElbow"].tolist() == [105, 113, 100]
    assert mm["LWrist"].tolist() == [160.95, 113, 100]
    assert mm["LHand"].tolist() == [218.7, 113, 87.69]
    assert mm["RElbow"].tolist() == [105, -113, 100]
    assert mm["LHip"].tolist() == [0, 50, -85]
    assert mm["LKnee"].tolist() == [0, 50, -185]
    assert mm["RAnkle"].tolist() == [0, -50, -287.9]
    assert mm["LSole"].tolist() == [0, 50, -333.01]


def test_positive_shoulder_pitch_lowers_the_arm_and_positive_knee_pitch_folds_the_shin_back():
    q = np.zeros(robot.n_joints)
    q[robot.index["LShoulderPitch"]] = np.pi / 2
    q[robot.index["LKneePitch"]] = np.pi / 2
    pts = kin.points(q)
    assert pts["LElbow"][2] == pytest.approx(0.100 - 0.105)  # straight down from the shoulder
    assert pts["LAnkle"][0] == pytest.approx(-0.1029)  # shin points backward


def test_hip_yaw_pitch_turns_each_leg_about_its_mirrored_45_degree_axis():
    q = np.zeros(robot.n_joints)
    q[robot.index["LHipYawPitch"]] = q[robot.index["RHipYawPitch"]] = -0.6
    f = kin.joint_frames(q)
    s = np.sqrt(0.5)
    for side, axis in (("L", np.array([0, s, -s])), ("R", np.array([0, s, s]))):
        rot = f[side + "HipYawPitch"][:3, :3]
        assert np.allclose(rot @ axis, axis)  # the axis is fixed under its own rotation
        assert not np.allclose(rot, np.eye(3))
    # the two thighs yaw in opposite directions (mirror), both pitch the same way
    lk, rk = kin.points(q)["LKnee"], kin.points(q)["RKnee"]
    assert lk[0] == pytest.approx(rk[0]) and lk[1] - 0.05 == pytest.approx(-(rk[1] + 0.05))
