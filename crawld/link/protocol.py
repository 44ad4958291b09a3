"""Bridge protocol: zenoh keys and the compact binary sensor / command messages (docs/protocol.md).

Little-endian, fixed layout, one version byte. Every decode checks magic, version, kind, joint
count, exact size and finiteness, and raises ProtocolError otherwise: a receiver counts and
logs that and applies nothing.
"""

from __future__ import annotations

import math
import struct
from functools import lru_cache
from dataclasses import dataclass, field

import numpy as np

MAGIC = b"CRW"
# 2: the sensor sample ends with the health block (joint temperature, current, temperature
# status; the battery's current, temperature, charging) and the HAS_* byte saying what is real
VERSION = 2
KIND_SENSOR = 1
KIND_COMMAND = 2

# magic(3s) version(B) kind(B) flags(B) n_joints(H) seq(Q) stamp_ns(q)
HEADER = struct.Struct("<3sBBBHQq")

# Contact bits in Sensor.contacts (sim: from contact points; real NAO: FSR / bumpers summary).
CONTACT_BITS = ("LHand", "RHand", "LKnee", "RKnee", "LFoot", "RFoot", "Torso", "Head")

FLAG_POSE_VALID = 0x01  # sensor: world pose is ground truth (simulation)
FLAG_SPEED_LIMIT = 0x01  # command: speed_limit field is meaningful

# Sensor.has: which health values the backend really has (a bit clear: the field is unknown,
# sent as NaN / STATUS_UNKNOWN, never as a made-up 0 °C or full battery)
HAS_TEMPERATURE = 0x01  # per joint °C (a joint without a sensor: NaN even with the bit set)
HAS_CURRENT = 0x02  # per joint motor current, A
HAS_TEMP_STATUS = 0x04  # per joint 0 normal, 1 hot, 2 very hot, 3 critical (NAO's JointStatus)
HAS_BATTERY = 0x08  # Sensor.battery, the charge 0..1
HAS_BATTERY_CURRENT = 0x10  # A, negative while discharging
HAS_BATTERY_TEMPERATURE = 0x20  # °C
HAS_CHARGING = 0x40
STATUS_UNKNOWN = 255  # a joint whose temperature status is not reported
BAD_STATUS = 254  # a reported status that is no 0..3 integer: passed on, refused and counted


def status_codes(values) -> np.ndarray:
    """A robot's temperature statuses as the protocol's uint8 codes (every bridge reads them
    this way): an integral 0..3 as read, None STATUS_UNKNOWN, anything else (7, 1.5, NaN, a
    string) BAD_STATUS, so that the daemon refuses and counts it rather than a bridge
    dropping the sample or taking it for 0."""
    out = np.empty(len(values), dtype=np.uint8)
    for i, x in enumerate(values):
        if x is None:
            out[i] = STATUS_UNKNOWN
        elif type(x) in (int, float) and float(x).is_integer() and 0 <= x <= 3:
            out[i] = int(x)
        else:
            out[i] = BAD_STATUS
    return out


def readings(values) -> np.ndarray:
    """A robot's numbers (°C, A) as floats, passed on for the daemon to judge: a value that is
    no finite plain number (None, a string, a bool, inf) is NaN, refused there, never 0."""
    v = np.array([float(x) if type(x) in (int, float) else math.nan for x in values])
    v[~np.isfinite(v)] = math.nan  # the protocol carries NaN as unknown; an inf is no reading
    return v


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
        # the daemon's query here, answered before it drops its token: an end on purpose
        "daemon_end": f"{p}/bridge/daemon_end",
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
    # health (docs/protocol.md "Health"): None / NaN is unknown; `has` says what is real
    temperature: np.ndarray | None = None  # °C per joint
    current: np.ndarray | None = None  # A per joint
    temp_status: np.ndarray | None = None  # uint8 per joint, 0..3 (STATUS_UNKNOWN: none)
    battery_current: float = math.nan  # A
    battery_temperature: float = math.nan  # °C
    charging: bool = False
    has: int = 0  # HAS_* bits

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
    # ... pose, then the health block: has, charging, temperature, current, battery current and
    # temperature (float32, NaN = unknown), the temperature statuses (uint8)
    return struct.Struct("<dQ" + _f32(3 * n) + "9fBf7f" + "BB" + _f32(2 * n + 2) + f"{n}B")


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


# The sensor body after the header: sim_time, ack, then 3n + 9 float32 (q, dq, stiffness, imu,
# gyro, acc) as one block, then contacts, battery and the pose (`_sensor_struct` spells it out).
_SIM_ACK = struct.Struct("<dQ")
_SENSOR_TAIL = struct.Struct("<Bf7f")
_HEALTH_HEAD = struct.Struct("<BB")


def _health_at(n: int) -> int:
    """Offset of the health block (has, charging) in a sensor message for n joints."""
    return HEADER.size + _SIM_ACK.size + 4 * (3 * n + 9) + _SENSOR_TAIL.size


def encode_sensor(s: Sensor) -> bytes:
    """The bytes of _sensor_struct(n).pack(sim_time, ack, *floats, contacts, battery, *pose)
    after the header, with the joint floats cast into one block (not made into 3n + 9 Python
    floats every period)."""
    flags = FLAG_POSE_VALID if s.pose_valid else 0
    n = len(s.q)
    buf = bytearray(sensor_size(n))
    HEADER.pack_into(buf, 0, MAGIC, VERSION, KIND_SENSOR, flags, n, s.seq, s.stamp_ns)
    at = HEADER.size + _SIM_ACK.size
    _SIM_ACK.pack_into(buf, HEADER.size, s.sim_time, s.ack)
    block, i = np.frombuffer(buf, "<f4", 3 * n + 9, at), 0
    for v, k in zip((s.q, s.dq, s.stiffness, s.imu_angle, s.gyro, s.acc), (n, n, n, 3, 3, 3)):
        if len(v) != k:
            raise struct.error(f"sensor field of {len(v)} values, expected {k}")
        block[i:i + k] = v  # float64 → float32, rounded as astype rounds
        i += k
    _SENSOR_TAIL.pack_into(buf, at + 4 * block.size, s.contacts, s.battery,
                           *np.asarray(s.pose, dtype="<f4"))
    at = _health_at(n)
    _HEALTH_HEAD.pack_into(buf, at, s.has, 1 if s.charging else 0)
    health = np.frombuffer(buf, "<f4", 2 * n + 2, at + _HEALTH_HEAD.size)
    for i, v in ((0, s.temperature), (n, s.current)):
        if v is None:
            health[i:i + n] = math.nan
        elif len(v) != n:
            raise struct.error(f"sensor health field of {len(v)} values, expected {n}")
        else:
            health[i:i + n] = v
    health[2 * n:] = (s.battery_current, s.battery_temperature)
    status = np.frombuffer(buf, "u1", n, at + _HEALTH_HEAD.size + 4 * health.size)
    if s.temp_status is None:
        status[:] = STATUS_UNKNOWN
    elif len(s.temp_status) != n:
        raise struct.error(f"sensor temp_status of {len(s.temp_status)} values, expected {n}")
    else:
        status[:] = s.temp_status
    return bytes(buf)


# CommandWriter packs the header with the body's ack and the trailing speed limit itself and
# casts the joint floats in as one block: the same bytes as _command_struct(n).pack(ack, *floats,
# limit) after the header (`<` packs without padding), without 52 float objects per tick.
_COMMAND_HEAD = struct.Struct(HEADER.format + "Q")
_F32 = struct.Struct("<f")
_U64 = struct.Struct("<Q")


class CommandWriter:
    """encode_command's bytes for n joints, written into one preallocated buffer: no Command,
    no concatenated or cast arrays per tick (the daemon's `encode` part, docs/benchmarks.md).
    Returns an immutable copy, which the transport may keep."""

    def __init__(self, n: int):
        self.n, head = n, _COMMAND_HEAD.size
        self._buf = bytearray(command_size(n))
        self._q = np.frombuffer(self._buf, "<f4", n, head)
        self._stiffness = np.frombuffer(self._buf, "<f4", n, head + 4 * n)
        self._limit_at = head + 8 * n

    def encode(self, seq: int, stamp_ns: int, ack: int, q: np.ndarray, stiffness: np.ndarray,
               speed_limit: float | None = None) -> bytes:
        if len(q) != self.n or len(stiffness) != self.n:
            raise ValueError(f"command of {len(q)} / {len(stiffness)} joints, writer for {self.n}")
        flags = FLAG_SPEED_LIMIT if speed_limit is not None else 0
        _COMMAND_HEAD.pack_into(self._buf, 0, MAGIC, VERSION, KIND_COMMAND, flags, self.n, seq,
                                stamp_ns, ack)
        np.copyto(self._q, q, casting="same_kind")  # float64 → float32 as astype rounds it
        np.copyto(self._stiffness, stiffness, casting="same_kind")
        _F32.pack_into(self._buf, self._limit_at, speed_limit if speed_limit is not None else 1.0)
        return bytes(self._buf)


def encode_command(c: Command) -> bytes:
    return CommandWriter(len(c.q)).encode(c.seq, c.stamp_ns, c.ack, c.q, c.stiffness,
                                          c.speed_limit)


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


def decode_sensor(buf: bytes, n: int) -> Sensor:
    """The sensor message of a robot with n joints."""
    flags, seq, stamp = _header(buf, KIND_SENSOR, n, sensor_size(n))
    at = HEADER.size + _SIM_ACK.size
    sim_time, ack = _SIM_ACK.unpack_from(buf, HEADER.size)
    arr = np.frombuffer(buf, "<f4", 3 * n + 9, at).astype(float)  # the values struct gives
    at += 4 * arr.size
    contacts = buf[at]
    tail = np.frombuffer(buf, "<f4", 8, at + 1).astype(float)  # battery, then the pose
    if not (math.isfinite(sim_time) and np.isfinite(arr).all() and np.isfinite(tail).all()):
        raise ProtocolError("sensor contains NaN or inf")
    battery, pose = float(tail[0]), tail[1:]
    at = _health_at(n)
    has, charging = _HEALTH_HEAD.unpack_from(buf, at)
    health = np.frombuffer(buf, "<f4", 2 * n + 2, at + _HEALTH_HEAD.size).astype(float)
    if np.isinf(health).any():  # NaN is the wire's "unknown"; an infinity is no reading at all
        raise ProtocolError("sensor health contains inf")
    # the statuses are passed on as sent: the daemon's protection judges (and counts) bad ones
    status = np.frombuffer(buf, "u1", n, at + _HEALTH_HEAD.size + 4 * health.size).copy()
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
        temperature=health[:n],
        current=health[n:2 * n],
        temp_status=status,
        battery_current=float(health[2 * n]),
        battery_temperature=float(health[2 * n + 1]),
        charging=bool(charging),
        has=has,
    )


def decode_command(buf: bytes, n: int) -> Command:
    """The command message for a robot with n joints."""
    flags, seq, stamp = _header(buf, KIND_COMMAND, n, command_size(n))
    (ack,) = _U64.unpack_from(buf, HEADER.size)
    # q, stiffness and the speed limit: one float32 block, as float64 (the values struct gives)
    arr = np.frombuffer(buf, "<f4", 2 * n + 1, HEADER.size + _U64.size).astype(float)
    if not np.isfinite(arr).all():
        raise ProtocolError("command contains NaN or inf")
    limit = float(arr[2 * n])
    stiffness = arr[n : 2 * n]
    if stiffness.min() < 0 or stiffness.max() > 1:
        raise ProtocolError("command stiffness outside 0..1")
    speed_limit = None
    if flags & FLAG_SPEED_LIMIT:
        if not 0 < limit <= 1:
            raise ProtocolError(f"command speed_limit {limit} outside (0, 1]")
        speed_limit = limit
    return Command(seq=seq, stamp_ns=stamp, ack=ack, q=arr[:n], stiffness=stiffness,
                   speed_limit=speed_limit)
