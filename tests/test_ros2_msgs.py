"""crawld's ROS 2 messages on the wire are ROS 2's: for the same values, every type the gateway
publishes (and the Twist it reads) serialises to exactly the bytes of rosbags, an independent
implementation of ROS 2's message types and their CDR (XCDR1, little-endian, 4-byte
encapsulation header first)."""

import dataclasses
import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from crawld import robots
from crawld.ros2 import convert, msgs

TS = get_typestore(Stores.ROS2_HUMBLE)


def ros_name(obj) -> str:
    """'geometry_msgs::msg::dds_::Twist_' → 'geometry_msgs/msg/Twist'."""
    pkg, kind, _, name = type(obj).__idl_typename__.split("::")
    return f"{pkg}/{kind}/{name[:-1]}"


def as_rosbags(obj):
    """The same values as a rosbags message, field by field under rosbags' own field names
    (a name crawld's type lacks or spells otherwise fails here)."""
    cls = TS.types[ros_name(obj)]
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name == "__msgtype__" or "ClassVar" in str(f.type):  # constants
            continue
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            v = as_rosbags(v)
        elif isinstance(v, list) and v and dataclasses.is_dataclass(v[0]):
            v = [as_rosbags(x) for x in v]
        elif isinstance(v, list) and "ndarray" in str(f.type):
            v = np.array(v, dtype=np.float64)
        kwargs[f.name] = v
    return cls(**kwargs)


def same_bytes(obj) -> bytes:
    ours = obj.serialize()
    theirs = TS.serialize_cdr(as_rosbags(obj), ros_name(obj))
    assert ours == bytes(theirs), f"{ros_name(obj)}:\n ours   {ours.hex()}\n rosbags {bytes(theirs).hex()}"
    return ours


ODOM = {"x": 1.25, "y": -0.5, "yaw_deg": 30.0, "vx": 0.1, "wz": 0.03}
T = 1_766_361_600.123456789


def test_odometry_bytes_equal_rosbags_and_carry_the_pose_twist_and_covariances():
    od = convert.odometry(ODOM, T, "nao1/odom", "nao1/base_link")
    same_bytes(od)
    assert (od.header.frame_id, od.child_frame_id) == ("nao1/odom", "nao1/base_link")
    q = od.pose.pose.orientation
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(math.radians(30))
    cov = np.reshape(od.pose.covariance, (6, 6))
    assert np.all(np.diag(cov) > 0) and np.count_nonzero(cov) == 6
    assert (od.twist.twist.linear.x, od.twist.twist.angular.z) == (0.1, 0.03)


def test_tf_message_bytes_equal_rosbags_with_odom_to_base_link():
    tf = convert.transform(ODOM, T, "odom", "base_link")
    same_bytes(tf)
    (ts,) = tf.transforms
    assert (ts.header.frame_id, ts.child_frame_id) == ("odom", "base_link")
    assert (ts.transform.translation.x, ts.transform.translation.y) == (1.25, -0.5)


def test_joint_state_bytes_equal_rosbags_with_every_joint_of_the_robot():
    nao = robots.get("nao")
    q = np.linspace(-1, 1, nao.n_joints)
    js = convert.joint_state(nao.names, q, q / 2, T)
    same_bytes(js)
    assert js.name == list(nao.names) and len(js.position) == len(js.velocity) == 26


def test_imu_bytes_equal_rosbags_and_orientation_is_the_imu_angles():
    m = convert.imu([0.1, -0.2, 0.3], [0.01, 0.02, 0.03], [0.5, 0.1, 9.81], T, "torso")
    same_bytes(m)
    q = m.orientation
    roll = math.atan2(2 * (q.w * q.x + q.y * q.z), 1 - 2 * (q.x ** 2 + q.y ** 2))
    pitch = math.asin(2 * (q.w * q.y - q.z * q.x))
    yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y ** 2 + q.z ** 2))
    assert (roll, pitch, yaw) == pytest.approx((0.1, -0.2, 0.3))


def test_diagnostic_array_bytes_equal_rosbags_for_daemon_and_gateway_entries():
    state = {"mode": "fault", "fault": "fall", "bridge": {"connected": True, "age_ms": 3.2},
             "loop": {"jitter_us": {"p99": 41.0, "max": 120.5}, "overruns": 0}}
    d = convert.diagnostics(state, {"cmd_vel_refused": 2, "last_error": "cmd_vel: nan"}, T, "nao")
    same_bytes(d)
    daemon, gateway = d.status
    assert daemon.level == msgs.ERROR and "fall" in daemon.message
    assert {kv.key: kv.value for kv in daemon.values}["loop_jitter_p99_us"] == "41.0"
    assert gateway.level == msgs.WARN and gateway.message == "cmd_vel: nan"
    stale = convert.diagnostics(None, {}, T, "nao")
    same_bytes(stale)
    assert stale.status[0].level == msgs.STALE


def test_clock_and_string_bytes_equal_rosbags():
    c = convert.clock(12.5)
    same_bytes(c)
    assert (c.clock.sec, c.clock.nanosec) == (12, 500_000_000)
    urdf = convert.robot_description(open(robots.get("nao").urdf).read())
    same_bytes(msgs.String(data=urdf))
    same_bytes(msgs.String(data=""))


def test_a_twist_serialised_by_rosbags_reads_as_crawlds_twist():
    V, Tw = TS.types["geometry_msgs/msg/Vector3"], TS.types["geometry_msgs/msg/Twist"]
    raw = bytes(TS.serialize_cdr(Tw(linear=V(x=0.1, y=0.2, z=0.0), angular=V(x=0.0, y=0.0, z=-0.03)),
                                 "geometry_msgs/msg/Twist"))
    t = msgs.Twist.deserialize(raw)
    assert (t.linear.x, t.linear.y, t.angular.z) == (0.1, 0.2, -0.03)
    assert same_bytes(t) == raw


def test_dds_type_names_are_rmws():
    assert msgs.Twist.__idl_typename__ == "geometry_msgs::msg::dds_::Twist_"
    assert msgs.Odometry.__idl_typename__ == "nav_msgs::msg::dds_::Odometry_"
    assert msgs.TFMessage.__idl_typename__ == "tf2_msgs::msg::dds_::TFMessage_"
