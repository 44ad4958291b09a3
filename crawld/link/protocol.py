"""Bridge protocol: zenoh keys and the compact binary sensor / command messages (docs/protocol.md).

Little-endian, fixed layout, one version byte. Every decode checks magic, version, kind, joint
count, exact size and finiteness, and raises ProtocolError otherwise: a receiver counts and
logs that and applies nothing.
"""

from __future__ import annotations

import struct
from functools import lru_cache
from dataclasses import dataclass, field

import numpy as np

MAGIC = b"CRW"
VERSION = 1
KIND_SENSOR = 1
KIND_COMMAND = 2

# magic(3s) version(B) kind(B) flags(B) n_joints(H) seq(Q) stamp_ns(q)
HEADER = struct.Struct("<3sBBBHQq")

# Contact bits in Sensor.contacts (sim: from contact points; real NAO: FSR / bumpers summary).
CONTACT_BITS = ("LHand", "RHand", "LKnee", "RKnee", "LFoot", "RFoot", "Torso", "Head")

FLAG_POSE_VALID = 0x01  # sensor: world pose is ground truth (simulation)
FLAG_SPEED_LIMIT = 0x01  # command: speed_limit field is meaningful


def keys(robot: str) -> dict[str, str]:
    """All bridge-side zenoh keys for one robot."""
    p = f"crawl/{robot}"
    return {
        "sensors": f"{p}/bridge/sensors",
        "command": f"{p}/bridge/command",
        "status": f"{p}/bridge/status",
        "sim_reset": f"{p}/bridge/sim/reset",
        "sim_push": f"{p}/bridge/sim/push",
        "alive": f"{p}/alive/bridge",
        "daemon_alive": f"{p}/alive/daemon",
    }


class ProtocolError(ValueError):
    """A message that must not be applied (size, version, kind, joint count, NaN/inf)."""


def _f32(n: int) -> str:
    return f"{n}f"


@dataclass
class Sensor:
    """One sample from the robot. Angles rad, rates rad/s, acceleration m/s², time s."""

    seq: int
    stamp_ns: int  # sender's CLOCK_MONOTONIC when the sample was taken
    sim_time: float  # robot/simulation time, s (NAOqi: DCM time)
    ack: int  # seq of the last command applied before this sample (0 = none)
    q: np.ndarray  # joint positions, Body order
    dq: np.ndarray  # joint velocities
    stiffness: np.ndarray  # 0..1
    imu_angle: np.ndarray  # AngleX (roll), AngleY (pitch), AngleZ (yaw)
    gyro: np.ndarray  # 3
    acc: np.ndarray  # 3
    contacts: int = 0  # bitmask over CONTACT_BITS
    battery: float = 1.0  # 0..1
    pose: np.ndarray = field(default_factory=lambda: np.array([0, 0, 0, 0, 0, 0, 1.0]))
    pose_valid: bool = False  # world torso pose x,y,z,qx,qy,qz,qw is ground truth

    def contact(self, name: str) -> bool:
        return bool(self.contacts >> CONTACT_BITS.index(name) & 1)


@dataclass
class Command:
    """Joint targets for the bridge to apply until the next command."""

    seq: int
    stamp_ns: int  # sender's CLOCK_MONOTONIC when the command was made
    ack: int  # seq of the sensor sample this command answers (lockstep pairing, latency)
    q: np.ndarray  # position targets, Body order, rad
    stiffness: np.ndarray  # 0..1 per joint
    speed_limit: float | None = None  # fraction of max joint speed, (0, 1]


def _body(n: int) -> struct.Struct:
    return struct.Struct("<dQ" + _f32(3 * n) + "9fBf7f")


def _cmd_body(n: int) -> struct.Struct:
    return struct.Struct("<Q" + _f32(2 * n) + "f")


# The joint count is the robot's (crawld.robots.Robot.n_joints): each side passes its own, and
# a message for another count is refused.
@lru_cache(maxsize=None)
def _sensor_struct(n: int) -> struct.Struct:
    return _body(n)


@lru_cache(maxsize=None)
def _command_struct(n: int) -> struct.Struct:
    return _cmd_body(n)


def sensor_size(n: int) -> int:
    """Bytes of a sensor message for n joints."""
    return HEADER.size + _sensor_struct(n).size


def command_size(n: int) -> int:
    """Bytes of a command message for n joints."""
    return HEADER.size + _command_struct(n).size


def encode_sensor(s: Sensor) -> bytes:
    flags = FLAG_POSE_VALID if s.pose_valid else 0
    n = len(s.q)
    head = HEADER.pack(MAGIC, VERSION, KIND_SENSOR, flags, n, s.seq, s.stamp_ns)
    arrays = np.concatenate([s.q, s.dq, s.stiffness, s.imu_angle, s.gyro, s.acc]).astype("<f4")
    pose = np.asarray(s.pose, dtype="<f4")
    body = _sensor_struct(n).pack(s.sim_time, s.ack, *arrays, s.contacts, s.battery, *pose)
    return head + body


# encode_command packs the header with the body's ack and the trailing speed limit itself and
# copies the joint floats as one block: the same bytes as _COMMAND.pack(ack, *floats, limit)
# (`<` packs without padding), without making 52 float objects every control tick.
_COMMAND_HEAD = struct.Struct(HEADER.format + "Q")
_F32 = struct.Struct("<f")


def encode_command(c: Command) -> bytes:
    flags = FLAG_SPEED_LIMIT if c.speed_limit is not None else 0
    head = _COMMAND_HEAD.pack(MAGIC, VERSION, KIND_COMMAND, flags, len(c.q), c.seq, c.stamp_ns,
                              c.ack)
    arrays = np.concatenate((c.q, c.stiffness)).astype("<f4")
    return b"".join((head, arrays.tobytes(),
                     _F32.pack(c.speed_limit if c.speed_limit is not None else 1.0)))


def _header(buf: bytes, kind: int, n_joints: int, size: int):
    if len(buf) < HEADER.size:
        raise ProtocolError(f"message of {len(buf)} bytes is shorter than the header")
    magic, version, k, flags, n, seq, stamp = HEADER.unpack_from(buf)
    if magic != MAGIC:
        raise ProtocolError(f"bad magic {magic!r}")
    if version != VERSION:
        raise ProtocolError(f"version {version} not supported (this side speaks {VERSION})")
    if k != kind:
        raise ProtocolError(f"kind {k}, expected {kind}")
    if n != n_joints:
        raise ProtocolError(f"joint count {n}, expected {n_joints}")
    if len(buf) != size:
        raise ProtocolError(f"size {len(buf)} bytes, expected {size}")
    return flags, seq, stamp


def _finite(name: str, values) -> None:
    if not np.all(np.isfinite(values)):
        raise ProtocolError(f"{name} contains NaN or inf")


def decode_sensor(buf: bytes, n: int) -> Sensor:
    """The sensor message of a robot with n joints."""
    flags, seq, stamp = _header(buf, KIND_SENSOR, n, sensor_size(n))
    v = _sensor_struct(n).unpack_from(buf, HEADER.size)
    sim_time, ack = v[0], v[1]
    arr = np.array(v[2 : 2 + 3 * n + 9], dtype=float)
    contacts, battery = v[2 + 3 * n + 9], v[3 + 3 * n + 9]
    pose = np.array(v[4 + 3 * n + 9 :], dtype=float)
    _finite("sensor", np.concatenate([[sim_time, battery], arr, pose]))
    return Sensor(
        seq=seq,
        stamp_ns=stamp,
        sim_time=sim_time,
        ack=ack,
        q=arr[:n],
        dq=arr[n : 2 * n],
        stiffness=arr[2 * n : 3 * n],
        imu_angle=arr[3 * n : 3 * n + 3],
        gyro=arr[3 * n + 3 : 3 * n + 6],
        acc=arr[3 * n + 6 : 3 * n + 9],
        contacts=contacts,
        battery=battery,
        pose=pose,
        pose_valid=bool(flags & FLAG_POSE_VALID),
    )


def decode_command(buf: bytes, n: int) -> Command:
    """The command message for a robot with n joints."""
    flags, seq, stamp = _header(buf, KIND_COMMAND, n, command_size(n))
    v = _command_struct(n).unpack_from(buf, HEADER.size)
    arr = np.array(v[1 : 1 + 2 * n], dtype=float)
    limit = v[1 + 2 * n]
    _finite("command", np.append(arr, limit))
    stiffness = arr[n:]
    if np.any(stiffness < 0) or np.any(stiffness > 1):
        raise ProtocolError("command stiffness outside 0..1")
    speed_limit = None
    if flags & FLAG_SPEED_LIMIT:
        if not 0 < limit <= 1:
            raise ProtocolError(f"command speed_limit {limit} outside (0, 1]")
        speed_limit = limit
    return Command(seq=seq, stamp_ns=stamp, ack=v[0], q=arr[:n], stiffness=stiffness,
                   speed_limit=speed_limit)
