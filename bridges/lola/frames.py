"""LoLA's wire format (pure, no I/O): the joint order, the sensor map checked and mapped to our
Body order and units, and the reply map. bridges/lola/bridge.py drives the socket; the virtual LoLA and
its fuzzer build frames from the same constants.

A frame is acted on only if every key we read is present with the right number of plain numbers
(int or float, not bool or str), finite and physically plausible, and LoLA's other documented
keys have their shape (numbers, RobotConfig 4 strings); anything else is a FrameError naming the
field. Keys LoLA does not document are ignored (it may add some), but a map with more than
MAX_KEYS entries is refused before anything else is looked at.
"""

from __future__ import annotations

import math

import msgpack
import numpy as np

from crawld.link.protocol import BAD_STATUS, readings, status_codes
from crawld.link import protocol
from crawld.robots import NAO as robot

FRAME_S = 0.012
# LoLA's joint order (LoLA RoboCupper documentation, as nao_lola's lola_enums.hpp lists it): one
# HipYawPitch motor, the left name, drives both sides
JOINTS = ("HeadYaw", "HeadPitch", "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll",
          "LWristYaw", "LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch",
          "LAnkleRoll", "RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll",
          "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw", "LHand",
          "RHand")
TO_BODY = np.array([robot.index[n] for n in JOINTS])  # LoLA index → Body index
R_HYP = robot.index["RHipYawPitch"]
SIZES = {"Accelerometer": 3, "Angles": 2, "Battery": 4, "FSR": 8, "Gyroscope": 3, "Position": 25,
         "Stiffness": 25}  # what we read; the other keys (Current, Sonar, Touch, ...) are ignored
# LoLA's other keys: not read, but checked for shape, so that a truncated frame completed by the
# bytes of the next one (a stream cannot tell) is refused rather than taken for a frame
OTHER_SIZES = {"Current": 25, "Sonar": 2, "Temperature": 25, "Touch": 14, "Status": 25}
CONFIG_STRINGS = 4  # RobotConfig: body id, body version, head id, head version
MAX_KEYS = 64  # LoLA sends 13; a map far larger is not LoLA
# Plausible ranges, element by element. Positions: the joint range with a margin for
# calibration (beyond it a reading is not a joint's). The gyro's ±2000 °/s is 35 rad/s, the
# accelerometer's ±16 g 157 m/s²; an FSR reads kg (slightly negative when calibrated off).
POS_MARGIN = 0.3
_LO = {"Position": robot.lower[TO_BODY] - POS_MARGIN, "Stiffness": np.zeros(25),
       "Angles": np.full(2, -math.pi), "Gyroscope": np.full(3, -40.0),
       "Accelerometer": np.full(3, -200.0), "FSR": np.full(8, -5.0), "Battery": np.full(4, -1e4)}
_HI = {"Position": robot.upper[TO_BODY] + POS_MARGIN, "Stiffness": np.ones(25),
       "Angles": np.full(2, math.pi), "Gyroscope": np.full(3, 40.0),
       "Accelerometer": np.full(3, 200.0), "FSR": np.full(8, 50.0), "Battery": np.full(4, 1e4)}
FOOT_BITS = {"LFoot": 1 << protocol.CONTACT_BITS.index("LFoot"),
             "RFoot": 1 << protocol.CONTACT_BITS.index("RFoot")}


class FrameError(ValueError):
    """A LoLA frame we will not act on."""


def _items(obj: dict, key: str, n: int, types: tuple, what: str) -> list:
    v = obj.get(key)
    if v is None and key not in obj:
        raise FrameError(f"frame.{key}: missing")
    if not isinstance(v, list) or len(v) != n:
        got = f"{len(v)} items" if isinstance(v, list) else type(v).__name__
        raise FrameError(f"frame.{key}: expected {n} {what}s, got {got}")
    for i, x in enumerate(v):
        # type() rather than isinstance: bool is an int, and numpy would read "1.0" as 1.0
        if type(x) not in types:
            raise FrameError(f"frame.{key}[{i}]: expected a {what}, got {type(x).__name__}")
    return v


def _numbers(obj: dict, key: str, n: int) -> np.ndarray:
    a = np.array(_items(obj, key, n, (float, int), "number"), dtype=float)
    if not np.all(np.isfinite(a)):
        raise FrameError(f"frame.{key}[{int(np.argmin(np.isfinite(a)))}]: NaN or inf")
    bad = (a < _LO[key]) | (a > _HI[key])
    if bad.any():
        i = int(np.argmax(bad))
        raise FrameError(f"frame.{key}[{i}]: {a[i]:.6g} outside {_LO[key][i]:.4g}..{_HI[key][i]:.4g}")
    return a


def parse_frame(obj, fsr_contact_kg: float) -> dict:
    """Validate one decoded LoLA sensor map; Body-order arrays and our units out."""
    if not isinstance(obj, dict):
        raise FrameError(f"frame: expected a map, got {type(obj).__name__}")
    if len(obj) > MAX_KEYS:
        raise FrameError(f"frame: {len(obj)} keys, at most {MAX_KEYS}")
    out = {key: _numbers(obj, key, n) for key, n in SIZES.items()}
    for key, n in OTHER_SIZES.items():
        _items(obj, key, n, (float, int), "number")
    _items(obj, "RobotConfig", CONFIG_STRINGS, (str,), "string")
    q, s = np.zeros(robot.n_joints), np.zeros(robot.n_joints)
    q[TO_BODY], s[TO_BODY] = out["Position"], out["Stiffness"]
    q[R_HYP], s[R_HYP] = q[robot.index["LHipYawPitch"]], s[robot.index["LHipYawPitch"]]
    fsr = out["FSR"]
    contacts = ((FOOT_BITS["LFoot"] if fsr[:4].sum() > fsr_contact_kg else 0)
                | (FOOT_BITS["RFoot"] if fsr[4:].sum() > fsr_contact_kg else 0))
    x, y = out["Angles"]
    charge, _, b_current, b_temp = out["Battery"]
    return {"q": q, "stiffness": s, "imu_angle": np.array([x, y, 0.0]),
            "gyro": out["Gyroscope"], "acc": out["Accelerometer"], "contacts": contacts,
            "battery": float(min(1.0, max(0.0, charge))), **_health(obj),
            "battery_current": b_current, "battery_temperature": b_temp}


LOLA_HAS = (protocol.HAS_TEMPERATURE | protocol.HAS_CURRENT | protocol.HAS_TEMP_STATUS
            | protocol.HAS_BATTERY | protocol.HAS_BATTERY_CURRENT | protocol.HAS_BATTERY_TEMPERATURE)


def _health(obj: dict) -> dict:
    """Temperature (°C), Current (A) and Status per joint, Body order (RHipYawPitch: the one
    motor's, LHipYawPitch's). Passed on as read, NaN included: one bad sensor must not drop the
    frame's control values; the daemon's protection judges them (crawld/core/protect.py)."""
    out = {}
    for key, name in (("Temperature", "temperature"), ("Current", "current")):
        v = np.full(robot.n_joints, math.nan)
        v[TO_BODY] = readings(obj[key])
        v[R_HYP] = v[robot.index["LHipYawPitch"]]
        out[name] = v
    st = np.full(robot.n_joints, BAD_STATUS, dtype=np.uint8)
    st[TO_BODY] = status_codes(obj["Status"])
    st[R_HYP] = st[robot.index["LHipYawPitch"]]
    out["status"] = st
    return out


def command_frame(q: np.ndarray, s: np.ndarray) -> bytes:
    """Body-order positions and stiffness → LoLA's reply map (its joint order)."""
    return msgpack.packb({"Position": [float(v) for v in q[TO_BODY]],
                          "Stiffness": [float(v) for v in s[TO_BODY]]})
