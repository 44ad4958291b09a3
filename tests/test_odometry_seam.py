"""The odometry through the robot seam and the controller: the NAO's contact kinematics (a
compiled kernel) is its forward kinematics; status carries `odom`; a robot that does not say
where it touches the floor gets `odom` null, never a crash; the ground-truth pose in the
sample changes nothing."""

import math
from pathlib import Path

import numpy as np
import pytest

from crawld import robots
from crawld.config import Config
from crawld.core.rotations import rot_y
from crawld.daemon.controller import Controller
from crawld.link import protocol
from crawld.robots.nao import contacts

NAO = robots.get("nao")
MINI = robots.load(Path(__file__).parent / "data" / "robots" / "mini")
DT = 0.01


def test_the_contact_kernel_is_the_forward_kinematics():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(NAO.lower, NAO.upper)
        np.testing.assert_allclose(NAO.contact_points(q), contacts.contact_frames_reference(q),
                                   atol=1e-12)


def test_in_the_spawn_pose_fists_and_knee_pads_touch_the_floor_together():
    q = NAO.crawl()
    height, pitch = NAO.spawn_pose(q)
    z = (rot_y(pitch) @ NAO.contact_points(q)[:, :3, 3].T)[2] + height
    np.testing.assert_allclose(z - np.array(NAO.contact_radii), 0.002, atol=1e-6)


def sample(robot, q, contacts_bits: int, pose=None, seq=1, t=0.0) -> protocol.Sensor:
    n = robot.n_joints
    s = protocol.Sensor(seq=seq, stamp_ns=0, sim_time=t, ack=0, q=np.array(q, float),
                        dq=np.zeros(n), stiffness=np.ones(n),
                        imu_angle=np.array([0.0, 0.5, 0.0]), gyro=np.zeros(3),
                        acc=np.array([0, 0, 9.81]), contacts=contacts_bits)
    if pose is not None:
        s.pose, s.pose_valid = np.array(pose, float), True
    return s


def crawl_odom(robot, seconds: float, pose_of=None) -> tuple[Controller, list[dict]]:
    """start, crawl with the hands and knees touching; the robot tracks each command."""
    c = Controller(Config(), np.random.default_rng(1), robot=robot)
    s = sample(robot, robot.crawl(), 0b1111)
    c.update(s, DT)
    c.command("mode", "start")
    out = []
    for i in range(int(round(seconds / DT))):
        q, _ = c.update(s, DT)
        pose = None if pose_of is None else pose_of(i)
        s = sample(robot, q, 0b1111, pose, seq=i + 2, t=(i + 1) * DT)
        out.append(c.snapshot()["odom"])
    return c, out


def test_status_carries_odom_for_a_robot_with_contact_kinematics():
    c, odom = crawl_odom(NAO, 8.0)
    assert set(odom[-1]) == {"x", "y", "yaw_deg", "vx", "wz"}
    assert all(math.isfinite(v) for v in odom[-1].values())
    # joints that follow the command while the hands and knees touch: the crawl's strokes
    assert c.mode == "crawling" and odom[-1]["x"] != 0.0


def test_a_robot_without_contact_points_gets_no_odometry_and_no_crash():
    assert MINI.contact_points is None
    c, odom = crawl_odom(MINI, 3.0)
    assert c.mode in ("posture", "crawling") and c.odom is None
    assert odom[-1] is None


def test_the_ground_truth_pose_in_the_sample_changes_nothing():
    rng = np.random.default_rng(0)
    _, plain = crawl_odom(NAO, 6.0)
    _, wild = crawl_odom(NAO, 6.0, pose_of=lambda i: (*rng.normal(size=3) * 10, 0, 0, 0, 1))
    assert plain == wild


def test_robot_refuses_contact_points_without_names_cells_and_radii():
    import dataclasses
    with pytest.raises(ValueError, match="contact_points needs contact_names"):
        dataclasses.replace(NAO, contact_cells=("LArm",))


def test_a_bridge_lost_and_back_keeps_the_odometry_a_robot_restarted_starts_again():
    c, _ = crawl_odom(NAO, 6.0)
    x = c.odom.odom.x
    assert x != 0.0
    s = c.last_sensor
    c.sensor_lost()  # the bridge's liveliness flaps: the same robot comes back
    back = sample(NAO, s.q, 0b1111, seq=s.seq + 1, t=s.sim_time + DT)
    c.update(back, DT)
    assert c.odom.odom.x == x
    c.update(sample(NAO, s.q, 0b1111, seq=1, t=0.0), DT)  # robot time backwards: a sim reset
    assert c.odom.odom.x == 0.0 and c.odom.odom.y == 0.0
