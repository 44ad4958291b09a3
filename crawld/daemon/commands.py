"""Parsing and validation of the daemon's zenoh commands (cmd/speed, cmd/turn, cmd/gait,
cmd/mode). Pure: bytes in, a value or a CommandError naming the field and the allowed range out.
"""

from __future__ import annotations

import json
import math

import numpy as np

from crawld.config import CommandConfig, TurnConfig

GAITS = ("crawl", "trot", "pace", "bound", "walk")
MODES = ("start", "stop", "rest")
MAX_PAYLOAD = 256


class CommandError(ValueError):
    """A refused command; str() is the reason users see (field + allowed range)."""


def payload_value(raw: bytes, field: str):
    """Plain UTF-8 text (`1.5`, `crawl`) or JSON {"value": ...} → the value (str or number)."""
    if not raw:
        raise CommandError(f"{field}: empty payload")
    if len(raw) > MAX_PAYLOAD:
        raise CommandError(f"{field}: payload longer than {MAX_PAYLOAD} bytes")
    try:
        text = raw.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise CommandError(f"{field}: payload is not UTF-8 text") from None
    if not text or not text.isprintable():
        raise CommandError(f"{field}: payload must be printable text")
    if text.startswith("{"):
        try:
            obj = json.loads(text)
        except json.JSONDecodeError:
            raise CommandError(f'{field}: malformed JSON, expected {{"value": ...}}') from None
        if not isinstance(obj, dict) or set(obj) != {"value"}:
            raise CommandError(f'{field}: JSON payload must be exactly {{"value": ...}}')
        return obj["value"]
    return text


def _number(value, field: str, lo: float, hi: float, zero: str = "") -> float:
    """A finite number in [lo, hi]; `zero` names what 0 means when 0 is allowed outside it."""
    allowed = (f"0 ({zero}) or " if zero else "") + f"a number in [{lo:g}, {hi:g}]"
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise CommandError(f"{field}: expected {allowed}, got {value!r}")
    try:
        v = float(value)
    except ValueError:
        raise CommandError(f"{field}: expected {allowed}, got {value!r}") from None
    if not math.isfinite(v) or not (lo <= v <= hi or (zero and v == 0.0)):
        raise CommandError(f"{field}: expected {allowed}, got {value!r}")
    return v


def _word(value, field: str, words: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in words:
        raise CommandError(f"{field}: expected one of {', '.join(words)}, got {value!r}")
    return value


def vx_range(limits: CommandConfig) -> tuple[float, float]:
    """The forward speeds (m/s) the gait reaches: the speed curve over [speed_min, speed_max].
    (Turning at up to max_rate_dps costs no speed along the path, measured: docs/gait.md.)"""
    s, v = zip(*limits.speed_curve)
    return (float(np.interp(limits.speed_min, s, v)), float(np.interp(limits.speed_max, s, v)))


def velocity(raw: bytes, limits: CommandConfig, turn: TurnConfig) -> tuple[float, float]:
    """cmd/vel JSON {"vx": m/s, "wz": rad/s} (ROS cmd_vel: x forward, z up, CCW +) → (speed,
    turn, vx, wz): vx through the measured speed curve, wz as a fraction of the yaw-rate set-point's range at that speed
    (crawld.core.steering). Outside what the gait reaches: refused, naming the range."""
    from crawld.core.steering import max_rate_dps

    if not raw or len(raw) > MAX_PAYLOAD:
        raise CommandError(f'vel: expected JSON {{"vx": m/s, "wz": rad/s}} of at most '
                           f"{MAX_PAYLOAD} bytes")
    try:
        obj = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise CommandError('vel: malformed JSON, expected {"vx": m/s, "wz": rad/s}') from None
    if not isinstance(obj, dict) or set(obj) != {"vx", "wz"}:
        raise CommandError('vel: JSON payload must be exactly {"vx": m/s, "wz": rad/s}')
    top_all = round(math.radians(max(max_rate_dps(turn, sp) for sp, _ in limits.speed_curve)), 4)
    wz = _number(obj["wz"], "vel.wz (rad/s)", -top_all, top_all)
    lo, hi = (round(v, 4) for v in vx_range(limits))
    vx = _number(obj["vx"], "vel.vx (m/s)", lo, hi, zero="hold still")
    if vx == 0.0:
        _number(wz, "vel.wz (rad/s) with vx 0", 0.0, 0.0)
        return 0.0, 0.0, 0.0, 0.0
    s, v = zip(*limits.speed_curve)
    speed = float(np.interp(vx, v, s))
    top = math.radians(max_rate_dps(turn, speed))
    _number(wz, f"vel.wz (rad/s) at vx {vx:g}", -round(top, 4), round(top, 4))
    return speed, (wz / top if top > 0 else 0.0), vx, wz


def parse(field: str, raw: bytes, limits: CommandConfig, turn: TurnConfig | None = None):
    """Validated value for one command key (speed/turn → float, gait/mode → word, vel →
    (speed, turn, vx, wz))."""
    if field == "vel":
        return velocity(raw, limits, turn or TurnConfig())
    value = payload_value(raw, field)
    if field == "speed":
        # 0 holds the CPG still (DESIGN); other values only inside the measured stable range
        return _number(value, "speed", limits.speed_min, limits.speed_max, zero="hold still")
    if field == "turn":
        return _number(value, "turn", -1.0, 1.0)
    if field == "gait":
        return _word(value, "gait", GAITS)
    if field == "mode":
        return _word(value, "mode", MODES)
    raise CommandError(f"unknown command {field!r}: expected speed, turn, gait, mode or vel")
