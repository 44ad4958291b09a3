"""The stop transition (eq 7, §II-C) measured on the robot's own joints.

While a limb's counterpart swings (y_opp < 0) and the limb itself is in stance (y ≥ 0), eq 7
holds the limb's cell, so its main (pitch) joint should stand still; in the rest of its stance
it strokes. The measure compares the main joint's speed in those two parts of the stance:

    held_ratio = median |q̇| while held / median |q̇| while stroking

≈ 0 when the supporting limb stops in pitch (the paper's stop transition), ≈ 1 when it keeps
stroking (feedback.stop = false). Pure numpy; times in s, angles in rad.
"""

from __future__ import annotations

import math

import numpy as np

from crawld.core.cpg import OPP
from crawld.core.gaits import LIMBS


def held_motion(t, q_main, y, since: float = 0.0) -> dict:
    """t (N,), q_main (N, 4) measured main-joint angles in LIMBS order, y (N, 4) CPG y.
    Returns {"held_dps": {limb: median |q̇| while held, °/s}, "stroke_dps": {...},
    "held_ratio": {limb: ratio}, "ratio": median of the limbs' ratios} over t ≥ since (NaN
    where a limb is never held or never strokes)."""
    t = np.asarray(t, dtype=float)
    q = np.asarray(q_main, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or q.shape != (t.size, len(LIMBS)) or y.shape != q.shape:
        raise ValueError(f"t (N,), q_main and y (N, {len(LIMBS)}): got {t.shape}, {q.shape}, "
                         f"{y.shape}")
    if t.size < 3:
        raise ValueError("held_motion: allowed: at least 3 samples")
    speed = np.degrees(np.abs(np.gradient(q, t, axis=0)))
    after = t >= since
    out: dict = {"held_dps": {}, "stroke_dps": {}, "held_ratio": {}}
    for i, limb in enumerate(LIMBS):
        stance = after & (y[:, i] >= 0.0)
        held, stroke = stance & (y[:, OPP[i]] < 0.0), stance & (y[:, OPP[i]] >= 0.0)
        h = float(np.median(speed[held, i])) if held.any() else math.nan
        s = float(np.median(speed[stroke, i])) if stroke.any() else math.nan
        out["held_dps"][limb], out["stroke_dps"][limb] = h, s
        out["held_ratio"][limb] = h / s if s > 0 else math.nan
    ratios = [r for r in out["held_ratio"].values() if math.isfinite(r)]
    out["ratio"] = float(np.median(ratios)) if ratios else math.nan
    return out
