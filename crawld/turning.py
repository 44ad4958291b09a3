"""Turning (§III-C2, eq 9): turn ∈ [−1, 1] (+1 = full left, counter-clockwise from above) →
hip-roll amplitudes Al, Ar and per-side stride factors. Pure.

Methods (config `turn.method`): `hiproll` (default) is the paper's — different hip-roll
amplitudes on the two sides; `stride` shortens the pitch strokes (ShoulderPitch, HipPitch) on the
inner side; `both` does the two together (turns about 6× harder, nearly on the spot).
docs/gait.md has the measured turn rates of each.
"""

from __future__ import annotations

from crawld.config import ExtendedConfig, TurnConfig


def hip_roll_amplitudes(turn: float, ext: ExtendedConfig, cfg: TurnConfig) -> tuple[float, float]:
    """(al, ar): the outer side keeps ext.hip_roll_amp, the side we turn toward gets
    diff_max·|turn| less, as in Fig 8 (left turn with Al = 0.15 < Ar = 0.25). Both stay in the
    paper's [0, 0.25] and |Al − Ar| ≤ diff_max ≤ 0.2 (eq 9: Rol ∝ |Al − Ar| / |Al + Ar|)."""
    base = ext.hip_roll_amp
    if cfg.method == "stride":
        return base, base
    diff = min(cfg.diff_max, base) * abs(turn)
    return (base - diff if turn > 0 else base), (base - diff if turn < 0 else base)


def stride_factors(turn: float, cfg: TurnConfig) -> tuple[float, float]:
    """(left, right) multipliers of the pitch strokes: 1 − stride_gain·|turn| on the inner side."""
    if cfg.method == "hiproll":
        return 1.0, 1.0
    g = cfg.stride_gain * abs(turn)
    return (1.0 - g, 1.0) if turn > 0 else (1.0, 1.0 - g)


def rol(al: float, ar: float) -> float:
    """eq 9: the degree of changing direction is proportional to |Al − Ar| / |Al + Ar|."""
    s = abs(al + ar)
    return abs(al - ar) / s if s > 0 else 0.0
