"""Malformed LoLA frames for `crawld virtual-lola --fuzz N` (pure: a seeded numpy Generator in,
bytes out). Each kind breaks one rule bridges/lola/frames.parse_frame checks, or the MessagePack
stream itself; a good frame is the starting point so that everything else in it is plausible.

Kinds that the bridge can refuse frame by frame (it reads on, no reply): wrong types, wrong
element types, short and long arrays, NaN/inf, implausible values, missing keys, unknown keys
in place of a known one, wrong nesting, not a map, huge arrays and maps within the bridge's
buffer. Kinds that break the stream (FATAL: nothing after them can be framed, the bridge
reconnects): bytes that are never MessagePack, a truncated map, map keys that are not strings,
a header declaring a huge map, one object larger than the bridge's buffer.
"""

from __future__ import annotations

import msgpack
import numpy as np

from bridges.lola.frames import SIZES

FATAL = ("invalid_byte", "truncated", "int_keys", "huge_declared", "oversize")
# weights: the stream-breaking kinds rare (each costs a reconnect), the huge ones rarer still
KINDS = {"wrong_type": 10, "wrong_element": 10, "short": 8, "long": 6, "nonfinite": 10,
         "implausible": 8, "missing_key": 8, "unknown_keys": 6, "nesting": 8, "not_a_map": 5,
         "huge_array": 1, "huge_map": 1,
         "invalid_byte": 0.15, "truncated": 0.25, "int_keys": 0.1, "huge_declared": 0.1,
         "oversize": 0.05}
_NAMES = list(KINDS)
_P = np.array(list(KINDS.values())) / sum(KINDS.values())
_ODD = ["1.0", None, True, False, b"\x00", {"x": 1}, [1.0]]
_IMPLAUSIBLE = {"Position": 10.0, "Stiffness": 1.5, "Angles": 4.0, "Gyroscope": 100.0,
                "Accelerometer": 1000.0, "FSR": 500.0, "Battery": 1e6}


def malformed(rng: np.random.Generator, good: dict) -> tuple[str, bytes]:
    """(kind, bytes) of one malformed frame built from the good map `good` (not modified)."""
    kind = _NAMES[int(rng.choice(len(_NAMES), p=_P))]
    return kind, _build(kind, rng, good)


def _build(kind: str, rng, good: dict) -> bytes:
    m = {k: (list(v) if isinstance(v, list) else v) for k, v in good.items()}
    key = list(SIZES)[int(rng.integers(len(SIZES)))]
    pick = lambda seq: seq[int(rng.integers(len(seq)))]  # noqa: E731
    i = int(rng.integers(SIZES[key]))
    if kind == "wrong_type":
        m[key] = pick(["25 floats", 3, 1.5, None, True, {"x": 1.0}, b"\x01\x02"])
    elif kind == "wrong_element":
        m[key][i] = pick(_ODD)
    elif kind == "short":
        m[key] = m[key][:int(rng.integers(SIZES[key]))]
    elif kind == "long":
        m[key] = m[key] + [0.0] * int(rng.integers(1, 30))
    elif kind == "nonfinite":
        m[key][i] = pick([float("nan"), float("inf"), float("-inf")])
    elif kind == "implausible":
        m[key][i] = _IMPLAUSIBLE[key] * pick([1.0, -1.0])
    elif kind == "missing_key":
        del m[key]
    elif kind == "unknown_keys":
        m[key.lower()] = m.pop(key)  # a near miss: the known key misspelt
        for j in range(int(rng.integers(1, 8))):
            m[f"Unknown{j}"] = [0.0] * int(rng.integers(1, 30))
    elif kind == "nesting":
        n = pick(["wrap", "rows", "map", "frame_in_list"])
        if n == "frame_in_list":
            return msgpack.packb([m])
        m[key] = {"wrap": [m[key]], "rows": [[x] for x in m[key]],
                  "map": {str(j): x for j, x in enumerate(m[key])}}[n]
    elif kind == "not_a_map":
        return msgpack.packb(pick([None, 0, 83.3, "Position", [0.0] * 25, b"\x00" * 25]))
    elif kind == "huge_array":
        m[key] = [0.0] * int(rng.integers(1000, 4000))  # ≤ 36 kB: within the bridge's buffer
    elif kind == "huge_map":
        m.update({f"k{j}": j for j in range(int(rng.integers(100, 3000)))})
    elif kind == "invalid_byte":
        return b"\xc1" + msgpack.packb(m)  # 0xc1 is never valid MessagePack
    elif kind == "truncated":
        b = msgpack.packb(m)
        return b[:int(rng.integers(1, len(b)))]
    elif kind == "int_keys":
        return msgpack.packb({**m, 7: 1.0})
    elif kind == "huge_declared":
        return b"\xdf\x7f\xff\xff\xff"  # map32 header: 2^31 - 1 pairs, none given
    elif kind == "oversize":
        return msgpack.packb({"Position": [0.0] * 20000})  # 180 kB: over the bridge's 64 kB
    else:
        raise ValueError(f"fuzz kind: unknown {kind!r}")
    return msgpack.packb(m)
