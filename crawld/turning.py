"""Turning (§III-C2, eq 9): turn ∈ [−1, 1] (+1 = full left, counter-clockwise from above) →
hip-roll amplitudes Al, Ar and per-side stride factors. Pure."""

from __future__ import annotations

from crawld.config import ExtendedConfig, TurnConfig


def hip_roll_amplitudes(turn: float, ext: ExtendedConfig, cfg: TurnConfig) -> tuple[float, float]:
    """(al, ar): the side we turn toward gets the smaller amplitude, as in Fig 8 (left turn with
    Al = 0.15 < Ar = 0.25). Rol ∝ |al − ar| / |al + ar| (eq 9); |al − ar| ≤ diff_max ≤ 0.2."""
    base = ext.hip_roll_amp  # ≤ 0.25 (paper's range for Al, Ar)
    if cfg.method == "stride":
        return base, base
    diff = min(cfg.diff_max, base) * abs(turn)
    al = base - diff if turn > 0 else base  # eq 9: Al, Ar ∈ [0, 0.25]
    ar = base - diff if turn < 0 else base
    return al, ar


def stride_factors(turn: float, cfg: TurnConfig) -> tuple[float, float]:
    """(left, right) multipliers of the pitch strokes: a shorter stride on the inner side."""
    if cfg.method == "hiproll":
        return 1.0, 1.0
    g = cfg.stride_gain * abs(turn)
    return (1.0 - g, 1.0) if turn > 0 else (1.0, 1.0 - g)


def rol(al: float, ar: float) -> float:
    """eq 9: the degree of changing direction is proportional to |Al − Ar| / |Al + Ar|."""
    s = abs(al + ar)
    return abs(al - ar) / s if s > 0 else 0.0
