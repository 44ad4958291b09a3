"""The ROS 2 message types crawld speaks, as Cyclone DDS IDL structs with the names and field
order ROS 2's DDS middlewares put on the wire.

rmw_cyclonedds_cpp (and rmw_fastrtps_cpp, which interoperates with it) maps the ROS type
`pkg/msg/Name` to the DDS type `pkg::msg::dds_::Name_`, with the message's fields in order and
XCDR1 payloads. These are plain final structs, so cyclonedds serialises them as XCDR1: their
bytes are checked against rosbags' independent CDR serialisation in tests/test_ros2_msgs.py.
The definitions follow ROS 2 Humble's (the same in Jazzy for these types). No
`from __future__ import annotations` here: cyclonedds reads the annotations as types.
"""


from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, sequence, uint8, uint32


def _name(ros: str) -> str:
    """'geometry_msgs/msg/Twist' → 'geometry_msgs::msg::dds_::Twist_' (rmw's DDS type name)."""
    pkg, kind, name = ros.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


# --- builtin_interfaces, std_msgs -------------------------------------------------------------
@dataclass
class Time(IdlStruct, typename=_name("builtin_interfaces/msg/Time")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename=_name("std_msgs/msg/Header")):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class String(IdlStruct, typename=_name("std_msgs/msg/String")):
    data: str = ""


@dataclass
class Clock(IdlStruct, typename=_name("rosgraph_msgs/msg/Clock")):
    clock: Time = field(default_factory=Time)


# --- geometry_msgs -------------------------------------------------------------------------------
@dataclass
class Vector3(IdlStruct, typename=_name("geometry_msgs/msg/Vector3")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Point(IdlStruct, typename=_name("geometry_msgs/msg/Point")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename=_name("geometry_msgs/msg/Quaternion")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Twist(IdlStruct, typename=_name("geometry_msgs/msg/Twist")):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class Pose(IdlStruct, typename=_name("geometry_msgs/msg/Pose")):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseWithCovariance(IdlStruct, typename=_name("geometry_msgs/msg/PoseWithCovariance")):
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class TwistWithCovariance(IdlStruct, typename=_name("geometry_msgs/msg/TwistWithCovariance")):
    twist: Twist = field(default_factory=Twist)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Transform(IdlStruct, typename=_name("geometry_msgs/msg/Transform")):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped(IdlStruct, typename=_name("geometry_msgs/msg/TransformStamped")):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


# --- nav_msgs, tf2_msgs, sensor_msgs, diagnostic_msgs ----------------------------------------
@dataclass
class Odometry(IdlStruct, typename=_name("nav_msgs/msg/Odometry")):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


@dataclass
class TFMessage(IdlStruct, typename=_name("tf2_msgs/msg/TFMessage")):
    transforms: sequence[TransformStamped] = field(default_factory=list)


@dataclass
class JointState(IdlStruct, typename=_name("sensor_msgs/msg/JointState")):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class Imu(IdlStruct, typename=_name("sensor_msgs/msg/Imu")):
    header: Header = field(default_factory=Header)
    orientation: Quaternion = field(default_factory=Quaternion)
    orientation_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    angular_velocity: Vector3 = field(default_factory=Vector3)
    angular_velocity_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    linear_acceleration: Vector3 = field(default_factory=Vector3)
    linear_acceleration_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)


@dataclass
class KeyValue(IdlStruct, typename=_name("diagnostic_msgs/msg/KeyValue")):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename=_name("diagnostic_msgs/msg/DiagnosticStatus")):
    level: uint8 = 0  # IDL `octet` in ROS (byte): OK 0, WARN 1, ERROR 2, STALE 3
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename=_name("diagnostic_msgs/msg/DiagnosticArray")):
    header: Header = field(default_factory=Header)
    status: sequence[DiagnosticStatus] = field(default_factory=list)


OK, WARN, ERROR, STALE = 0, 1, 2, 3

__all__ = ["Clock", "DiagnosticArray", "DiagnosticStatus", "Header", "Imu", "JointState",
           "KeyValue", "Odometry", "Point", "Pose", "PoseWithCovariance", "Quaternion", "String",
           "TFMessage", "Time", "Transform", "TransformStamped", "Twist", "TwistWithCovariance",
           "Vector3"]
