"""Turning (§III-C2, eq 9): a turn effort (+ = left, counter-clockwise from above) → hip-roll
amplitudes Al, Ar and per-side stride factors. Pure.

Open loop (`turn.control = "open"`, the paper's): turn ∈ [−1, 1] is the effort, by
`turn.method`: `hiproll` — different hip-roll amplitudes on the two sides (eq 9); `stride` —
shorter pitch strokes (ShoulderPitch, HipPitch) on the inner side; `both` — the two together.
Closed loop (crawld.core.steering), by the same `turn.method`: `hiproll` — the effort |u| ≤ 1
moves Al/Ar, and beyond 1 the inner strokes shorten as well, where hip roll alone cannot reach
the rate (NAO); `stride` — the inner strokes shorten by stride_gain·|u| from the first unit, the
hip rolls keep hip_roll_amp (the iCub, whose hip rolls turn it the wrong way: docs/icub.md);
`both` — the two together. In the slow crawl, which neither turns, the arms also sweep sideways
in stance (`allocate`).
docs/gait.md has the measured turn rates of each.
"""

from __future__ import annotations

import math

from crawld.config import ExtendedConfig, TurnConfig

HIP_ROLL_MAX = 0.25  # the paper's range of Al, Ar (§III-C2)


def hip_roll_amplitudes(turn: float, ext: ExtendedConfig, cfg: TurnConfig) -> tuple[float, float]:
    """(al, ar): the outer side keeps ext.hip_roll_amp, the side we turn toward gets
    diff_max·|turn| less, as in Fig 8 (left turn with Al = 0.15 < Ar = 0.25). Both stay in the
    paper's [0, 0.25] and |Al − Ar| ≤ diff_max ≤ 0.2 (eq 9: Rol ∝ |Al − Ar| / |Al + Ar|)."""
    base = ext.hip_roll_amp
    if cfg.method == "stride":
        return base, base
    diff = min(cfg.diff_max, base) * min(abs(turn), 1.0)
    return (base - diff if turn > 0 else base), (base - diff if turn < 0 else base)


def _shorten(turn: float, g: float) -> tuple[float, float]:
    return (1.0 - g, 1.0) if turn > 0 else (1.0, 1.0 - g)


def stride_factors(turn: float, cfg: TurnConfig) -> tuple[float, float]:
    """(left, right) multipliers of the pitch strokes: 1 − stride_gain·|turn| on the inner side."""
    if cfg.method == "hiproll":
        return 1.0, 1.0
    return _shorten(turn, cfg.stride_gain * abs(turn))


def effort_max(cfg: TurnConfig, speed: float = math.inf) -> float:
    """Largest closed-loop effort the allocation can use at this speed multiplier: the hip-roll
    unit (not by `stride`), and the stride range in units of stride_gain from
    turn.stride_min_speed up."""
    hip = 0.0 if cfg.method == "stride" else 1.0
    if speed < cfg.stride_min_speed or cfg.stride_gain <= 0:
        return max(hip, 1.0)  # the unit still sweeps the arms (turn.sweep_max)
    stride = cfg.stride_max / cfg.stride_gain
    return hip + stride if cfg.method == "hiproll" else max(hip, stride)


def allocate(u: float, ext: ExtendedConfig, cfg: TurnConfig, speed: float = 1.0,
             sweep_max: float = 0.0):
    """Closed-loop effort u → (al, ar, stride, sweep) by turn.method: hip roll (eq 9, |Al − Ar| =
    diff_max·|u| split evenly about hip_roll_amp, |u| ≤ 1; not by `stride`), stride asymmetry
    (stride_gain per unit of effort, beyond the hip-roll unit by `hiproll`, from the first by
    `stride` and `both`; not below turn.stride_min_speed, where it does not steer); the arms'
    sideways sweep sweep_max·u (turn.sweep_max at this speed: the slow crawl, which neither of
    the others turns)."""
    hr = max(-1.0, min(1.0, u))
    base = ext.hip_roll_amp
    al = ar = base
    if cfg.method != "stride":
        # split about the straight amplitude, Al + Ar constant: taking it all from the inner side
        # (as the open-loop map does) lowers the mean sway, and the limit cycle blurs (Fig 9 pitch
        # variation 0.116 vs 0.083 at effort −0.3, seed 2, docs/gait.md)
        half = min(cfg.diff_max / 2, base, HIP_ROLL_MAX - base) * hr  # both inside [0, 0.25]
        al, ar = base - half, base + half
    extra = (abs(u) - 1.0 if cfg.method == "hiproll" else abs(u)) * cfg.stride_gain
    top = cfg.stride_max if speed >= cfg.stride_min_speed else 0.0
    return al, ar, _shorten(u, min(max(extra, 0.0), top)), sweep_max * hr


def open_loop(turn: float, ext: ExtendedConfig, cfg: TurnConfig):
    """The paper's eq 9 mapping: (al, ar, stride, sweep 0) straight from turn."""
    al, ar = hip_roll_amplitudes(turn, ext, cfg)
    return al, ar, stride_factors(turn, cfg), 0.0


def rol(al: float, ar: float) -> float:
    """eq 9: the degree of changing direction is proportional to |Al − Ar| / |Al + Ar|."""
    s = abs(al + ar)
    return abs(al - ar) / s if s > 0 else 0.0
