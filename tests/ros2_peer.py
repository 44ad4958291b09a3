"""An independent ROS 2-style DDS participant, as a separate process: what a ROS 2 node with
rmw_cyclonedds_cpp puts on the wire, with its own type definitions (it imports nothing of
crawld). The tests drive it through stdin, one JSON object a line:

  {"twist": [vx, wz, vy]}  publish this Twist on rt/cmd_vel at 10 Hz until told otherwise
  {"nan": true}            publish one Twist with a NaN in linear.x
  {"quiet": true}          stop publishing Twists
  {"mode": "start"}        publish one std_msgs/String on rt/crawld/mode
  {"exit": true}

and read its stdout, one JSON object a line: {"ready": ...} once its writers match the gateway's
readers, {"odom": {...}} for every rt/odom sample, {"rates": {...}} once a second (samples of
rt/joint_states, rt/odom and rt/imu/data in the last second, and the joint count seen).
The DDS domain is its first argument; Cyclone's configuration comes from CYCLONEDDS_URI.
"""

import json
import math
import sys
import threading
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, sequence, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Vec(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vec
    angular: Vec


@dataclass
class Str(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


@dataclass
class Stamp(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Head(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Stamp
    frame_id: str


@dataclass
class Pt(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quat(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class PoseT(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Pt
    orientation: Quat


@dataclass
class PoseCov(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: PoseT
    covariance: array[float64, 36]


@dataclass
class TwistCov(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: array[float64, 36]


@dataclass
class Odom(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Head
    child_frame_id: str
    pose: PoseCov
    twist: TwistCov


@dataclass
class Joints(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Head
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


@dataclass
class ImuMsg(IdlStruct, typename="sensor_msgs::msg::dds_::Imu_"):
    header: Head
    orientation: Quat
    orientation_covariance: array[float64, 9]
    angular_velocity: Vec
    angular_velocity_covariance: array[float64, 9]
    linear_acceleration: Vec
    linear_acceleration_covariance: array[float64, 9]


def free_domain(taken=set()) -> int:
    """A DDS domain id (1..232) whose first discovery and data ports on 127.0.0.1 are free now
    and that this process has not handed out before: one per test keeps tests apart."""
    import random
    import socket

    ids = list(range(1, 233))
    random.shuffle(ids)
    for d in ids:
        if d in taken:
            continue
        base = 7400 + 250 * d  # Cyclone's port mapping: PB + DG·domain, then offsets
        try:
            for port in [base, *(base + 10 + 2 * i + k for i in range(6) for k in (0, 1))]:
                with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                    s.bind(("127.0.0.1", port))
        except OSError:
            continue
        taken.add(d)
        return d
    raise RuntimeError("no free DDS domain")


def say(obj) -> None:
    with LOCK:
        print(json.dumps(obj), flush=True)


LOCK = threading.Lock()


def main() -> int:
    dp = DomainParticipant(int(sys.argv[1]))
    qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
              Policy.History.KeepLast(10))
    cmd = DataWriter(dp, Topic(dp, "rt/cmd_vel", Twist), qos=qos)
    mode = DataWriter(dp, Topic(dp, "rt/crawld/mode", Str), qos=qos)
    odom = DataReader(dp, Topic(dp, "rt/odom", Odom), qos=qos)
    joints = DataReader(dp, Topic(dp, "rt/joint_states", Joints), qos=qos)
    imu = DataReader(dp, Topic(dp, "rt/imu/data", ImuMsg), qos=qos)
    end = time.monotonic() + 30
    while (not cmd.get_matched_subscriptions() or not mode.get_matched_subscriptions()) \
            and time.monotonic() < end:
        time.sleep(0.05)
    say({"ready": bool(cmd.get_matched_subscriptions())})
    state = {"twist": None, "exit": False}

    def commands():
        for line in sys.stdin:
            c = json.loads(line)
            if "twist" in c:
                state["twist"] = c["twist"]
            if c.get("quiet"):
                state["twist"] = None
            if "mode" in c:
                mode.write(Str(c["mode"]))
            if c.get("nan"):
                cmd.write(Twist(Vec(math.nan, 0.0, 0.0), Vec(0.0, 0.0, 0.0)))
            if c.get("exit"):
                break
        state["exit"] = True

    threading.Thread(target=commands, daemon=True).start()
    n = {"joint_states": 0, "odom": 0, "imu": 0}
    joints_seen, next_send, next_rates = 0, 0.0, time.monotonic() + 1.0
    while not state["exit"]:
        now = time.monotonic()
        if state["twist"] is not None and now >= next_send:
            vx, wz, vy = state["twist"]
            cmd.write(Twist(Vec(vx, vy, 0.0), Vec(0.0, 0.0, wz)))
            next_send = now + 0.1
        # (an InvalidSample, no data, comes when a writer goes: the gateway killed)
        for o in (o for o in odom.take(32) if isinstance(o, Odom)):
            n["odom"] += 1
            q = o.pose.pose.orientation
            say({"odom": {"t": now, "frame": o.header.frame_id, "child": o.child_frame_id,
                          "x": o.pose.pose.position.x, "y": o.pose.pose.position.y,
                          "yaw": 2 * math.atan2(q.z, q.w), "vx": o.twist.twist.linear.x,
                          "wz": o.twist.twist.angular.z}})
        for j in (j for j in joints.take(64) if isinstance(j, Joints)):
            n["joint_states"] += 1
            joints_seen = len(j.name) if len(j.position) == len(j.name) else -1
        n["imu"] += sum(isinstance(m, ImuMsg) for m in imu.take(64))
        if now >= next_rates:
            say({"rates": {**n, "joints": joints_seen}})
            n = dict.fromkeys(n, 0)
            next_rates += 1.0
        time.sleep(0.005)
    return 0


if __name__ == "__main__":
    sys.exit(main())
