"""Parsing and validation of the daemon's zenoh commands (cmd/speed, cmd/turn, cmd/gait,
cmd/mode). Pure: bytes in, a value or a CommandError naming the field and the allowed range out.
"""

from __future__ import annotations

import json
import math

from crawld.config import CommandConfig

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


def parse(field: str, raw: bytes, limits: CommandConfig):
    """Validated value for one command key (speed/turn → float, gait/mode → word)."""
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
    raise CommandError(f"unknown command {field!r}: expected speed, turn, gait or mode")
