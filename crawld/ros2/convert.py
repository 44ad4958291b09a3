"""Between crawld's values and ROS 2 messages. Pure: values in, messages (or a refusal) out.

Frames (REP 105): `odom` is the fixed frame the odometry integrates in, `base_link` the body,
here the NAO's torso (the published URDF adds a `base_link` root fixed to `torso`, so
robot_state_publisher hangs the model under it). The IMU sits in the torso.
"""

from __future__ import annotations

import math
import re

from crawld.ros2 import msgs

# Odometry covariances (row-major 6×6 over x, y, z, roll, pitch, yaw): the planar estimate's
# own axes get variances of the size the odometry errs by (a few % of the distance, the gyro's
# heading drift); z, roll and pitch are not estimated, so they get the large variance nav2 and
# robot_localization read as "ignore this axis".
UNKNOWN = 1e6
POSE_VARIANCE = (1e-3, 1e-3, UNKNOWN, UNKNOWN, UNKNOWN, 3e-3)  # m², m², ..., rad²
TWIST_VARIANCE = (4e-4, 4e-4, UNKNOWN, UNKNOWN, UNKNOWN, 1e-4)  # (m/s)², ..., (rad/s)²
# Imu: the IMU's angles (roll, pitch from the accelerometer and gyro; yaw integrated), the
# gyro's noise (sim.gyro_noise_dps 0.05 °/s per sample) and the accelerometer's, as variances
ORIENTATION_VARIANCE = (3e-4, 3e-4, 3e-3)  # rad²
GYRO_VARIANCE = 1e-6  # (rad/s)²
ACC_VARIANCE = 1e-2  # (m/s²)²


class Refused(ValueError):
    """An input message crawld does not apply; str() names the field and the allowed values."""


def diagonal(values, n: int) -> list[float]:
    out = [0.0] * (n * n)
    for i, v in enumerate(values):
        out[i * n + i] = float(v)
    return out


def stamp(t: float) -> msgs.Time:
    """Seconds (epoch or sim time) → builtin_interfaces/Time (nanosec in 0..1e9−1)."""
    ns = int(round(t * 1e9))
    return msgs.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def yaw_quaternion(yaw: float) -> msgs.Quaternion:
    return msgs.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def rpy_quaternion(roll: float, pitch: float, yaw: float) -> msgs.Quaternion:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll), the IMU angles' convention (NAO AngleX, AngleY, AngleZ)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return msgs.Quaternion(x=sr * cp * cy - cr * sp * sy, y=cr * sp * cy + sr * cp * sy,
                           z=cr * cp * sy - sr * sp * cy, w=cr * cp * cy + sr * sp * sy)


# --- in --------------------------------------------------------------------------------------
def twist_velocity(t: msgs.Twist) -> tuple[float, float, bool]:
    """(vx m/s, wz rad/s, whether another axis was non-zero) of a cmd_vel Twist. A crawl moves
    along x and turns about z only: linear.y/z and angular.x/y are ignored (and counted by the
    caller). Not finite anywhere: refused, nothing applied. The range is the daemon's to judge
    (cmd/vel answers with the allowed one)."""
    values = {"linear.x": t.linear.x, "linear.y": t.linear.y, "linear.z": t.linear.z,
              "angular.x": t.angular.x, "angular.y": t.angular.y, "angular.z": t.angular.z}
    bad = [k for k, v in values.items() if not math.isfinite(v)]
    if bad:
        raise Refused(f"cmd_vel: {', '.join(bad)} not finite (expected a number)")
    other = any(values[k] != 0.0 for k in ("linear.y", "linear.z", "angular.x", "angular.y"))
    return float(t.linear.x), float(t.angular.z), other


MODES = ("start", "stop", "rest")


def mode_word(s: msgs.String) -> str:
    """The crawld/mode String: one of start, stop, rest (surrounding whitespace allowed)."""
    word = s.data.strip()
    if word not in MODES:
        shown = s.data if len(s.data) <= 40 else s.data[:40] + "…"
        raise Refused(f"crawld/mode: expected one of {', '.join(MODES)}, got {shown!r}")
    return word


# --- out -------------------------------------------------------------------------------------
def odometry(odom: dict, t: float, odom_frame: str, base_frame: str) -> msgs.Odometry:
    """nav_msgs/Odometry from the daemon's odom {x, y, yaw_deg, vx, wz} (twist in base_link)."""
    yaw = math.radians(odom["yaw_deg"])
    return msgs.Odometry(
        header=msgs.Header(stamp=stamp(t), frame_id=odom_frame), child_frame_id=base_frame,
        pose=msgs.PoseWithCovariance(
            pose=msgs.Pose(position=msgs.Point(x=float(odom["x"]), y=float(odom["y"]), z=0.0),
                           orientation=yaw_quaternion(yaw)),
            covariance=diagonal(POSE_VARIANCE, 6)),
        twist=msgs.TwistWithCovariance(
            twist=msgs.Twist(linear=msgs.Vector3(x=float(odom["vx"])),
                             angular=msgs.Vector3(z=float(odom["wz"]))),
            covariance=diagonal(TWIST_VARIANCE, 6)))


def transform(odom: dict, t: float, odom_frame: str, base_frame: str) -> msgs.TFMessage:
    """tf2_msgs/TFMessage with odom → base_link from the same odom."""
    return msgs.TFMessage(transforms=[msgs.TransformStamped(
        header=msgs.Header(stamp=stamp(t), frame_id=odom_frame), child_frame_id=base_frame,
        transform=msgs.Transform(
            translation=msgs.Vector3(x=float(odom["x"]), y=float(odom["y"]), z=0.0),
            rotation=yaw_quaternion(math.radians(odom["yaw_deg"]))))])


def joint_state(names, q, dq, t: float) -> msgs.JointState:
    """sensor_msgs/JointState: every joint's measured position (rad) and velocity (rad/s). The
    bridge protocol carries no joint currents, so effort stays empty (JointState allows it)."""
    return msgs.JointState(header=msgs.Header(stamp=stamp(t), frame_id=""), name=list(names),
                           position=[float(v) for v in q], velocity=[float(v) for v in dq],
                           effort=[])


def imu(angle, gyro, acc, t: float, imu_frame: str) -> msgs.Imu:
    """sensor_msgs/Imu from the IMU's angles (roll, pitch, yaw), the gyro (rad/s) and the
    accelerometer (specific force, m/s²), all in the torso frame."""
    return msgs.Imu(
        header=msgs.Header(stamp=stamp(t), frame_id=imu_frame),
        orientation=rpy_quaternion(*(float(a) for a in angle)),
        orientation_covariance=diagonal(ORIENTATION_VARIANCE, 3),
        angular_velocity=msgs.Vector3(*(float(g) for g in gyro)),
        angular_velocity_covariance=diagonal((GYRO_VARIANCE,) * 3, 3),
        linear_acceleration=msgs.Vector3(*(float(a) for a in acc)),
        linear_acceleration_covariance=diagonal((ACC_VARIANCE,) * 3, 3))


def clock(t: float) -> msgs.Clock:
    return msgs.Clock(clock=stamp(t))


def _kv(values: dict) -> list[msgs.KeyValue]:
    return [msgs.KeyValue(key=k, value="" if v is None else str(v)) for k, v in values.items()]


def diagnostics(state: dict | None, gateway: dict, t: float, robot: str,
                stale: bool = False) -> msgs.DiagnosticArray:
    """diagnostic_msgs/DiagnosticArray: the daemon (mode, fault, bridge, loop jitter) and the
    gateway itself (what it relayed and refused). No daemon state (yet, or for too long): the
    daemon's entry is STALE."""
    out = []
    if state is None or stale:
        out.append(msgs.DiagnosticStatus(level=msgs.STALE, name=f"crawld/{robot}/daemon",
                                         message="no state from the daemon", hardware_id=robot))
    else:
        bridge, loop = state.get("bridge") or {}, state.get("loop") or {}
        jitter = (loop.get("jitter_us") or {})
        fault = state.get("fault") or ""
        level = (msgs.ERROR if state.get("mode") == "fault" else
                 msgs.WARN if not bridge.get("connected") else msgs.OK)
        out.append(msgs.DiagnosticStatus(
            level=level, name=f"crawld/{robot}/daemon", hardware_id=robot,
            message=f"mode {state.get('mode')}" + (f", fault: {fault}" if fault else ""),
            values=_kv({"mode": state.get("mode"), "fault": fault,
                        "bridge_connected": bridge.get("connected"),
                        "bridge_age_ms": bridge.get("age_ms"),
                        "sensors_refused": bridge.get("sensors_refused"),
                        "loop_jitter_p99_us": jitter.get("p99"),
                        "loop_jitter_max_us": jitter.get("max"),
                        "loop_overruns": loop.get("overruns")})))
    refused = gateway.get("cmd_vel_refused", 0) + gateway.get("mode_refused", 0)
    out.append(msgs.DiagnosticStatus(
        level=msgs.WARN if gateway.get("last_error") else msgs.OK,
        name=f"crawld/{robot}/ros2", hardware_id=robot,
        message=gateway.get("last_error") or f"{refused} refused", values=_kv(gateway)))
    return msgs.DiagnosticArray(header=msgs.Header(stamp=stamp(t), frame_id=""), status=out)


def robot_description(urdf: str, base: str = "base_link") -> str:
    """The robot's URDF with a `base_link` root fixed to its root link (the torso), so the
    odom → base_link transform carries the whole model (REP 105). Unchanged if it has one."""
    if re.search(rf'<link\s+name="{re.escape(base)}"', urdf):
        return urdf
    children = set(re.findall(r'<child\s+link="([^"]+)"', urdf))
    roots = [n for n in re.findall(r'<link\s+name="([^"]+)"', urdf) if n not in children]
    m = re.search(r"<robot\b[^>]*>", urdf)
    if len(roots) != 1 or m is None:
        return urdf
    add = (f'\n  <link name="{base}"/>\n  <joint name="{base}_joint" type="fixed">'
           f'<parent link="{base}"/><child link="{roots[0]}"/>'
           '<origin xyz="0 0 0" rpy="0 0 0"/></joint>')
    return urdf[:m.end()] + add + urdf[m.end():]
