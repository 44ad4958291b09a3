"""Gait analysis over recorded CPG outputs: swing onsets, period, duty factor, phase lags.

Pure functions over arrays. A swing onset is y crossing 0 downward (stance y ≥ 0 → swing
y < 0, crawld.core.cpg's convention), located by linear interpolation between samples. Lags are
how much later (in degrees of LArm's cycle) each limb starts its swing than LArm, in [0, 360).
Functions return NaN (or an empty result) when the record holds too few cycles.
"""

from __future__ import annotations

import math

import numpy as np

from crawld.core.gaits import LIMBS


def _crossings(t: np.ndarray, y: np.ndarray, down: bool) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"t and y: allowed: 1-D arrays of equal length, got {t.shape}, {y.shape}")
    a, b = y[:-1], y[1:]
    k = np.flatnonzero((a >= 0) & (b < 0)) if down else np.flatnonzero((a < 0) & (b >= 0))
    frac = a[k] / (a[k] - b[k])
    return t[k] + frac * (t[k + 1] - t[k])


def swing_onsets(t, y_i) -> np.ndarray:
    """Times at which y_i crosses 0 downward (stance → swing)."""
    return _crossings(t, y_i, down=True)


def stance_onsets(t, y_i) -> np.ndarray:
    """Times at which y_i crosses 0 upward (swing → stance)."""
    return _crossings(t, y_i, down=False)


def period(t, y_i, since: float = 0.0) -> float:
    """Median time between swing onsets after `since`, s."""
    on = swing_onsets(t, y_i)
    on = on[on >= since]
    return float(np.median(np.diff(on))) if on.size >= 2 else math.nan


def duty_factor(t, y_i, since: float = 0.0) -> float:
    """Stance fraction over the whole cycles (swing onset to swing onset) after `since`."""
    down = swing_onsets(t, y_i)
    down = down[down >= since]
    up = stance_onsets(t, y_i)
    stance = total = 0.0
    for d0, d1 in zip(down[:-1], down[1:]):
        u = up[(up > d0) & (up < d1)]
        if u.size:
            stance += d1 - u[0]
            total += d1 - d0
    return stance / total if total > 0 else math.nan


def cycle_lags(t, y, since: float = 0.0) -> np.ndarray:
    """Per LArm cycle after `since`: lag of RArm, LLeg, RLeg (degrees in [0, 360)), shape
    (cycles, 3). y: (N, 4) in LIMBS order. A cycle where a limb has no onset is dropped."""
    y = np.asarray(y, dtype=float)
    if y.ndim != 2 or y.shape[1] != len(LIMBS):
        raise ValueError(f"y: allowed: shape (N, {len(LIMBS)}), got {y.shape}")
    ref = swing_onsets(t, y[:, 0])
    ref = ref[ref >= since]
    others = [swing_onsets(t, y[:, i]) for i in range(1, len(LIMBS))]
    rows = []
    for t0, t1 in zip(ref[:-1], ref[1:]):
        row = []
        for on in others:
            hit = on[(on >= t0) & (on < t1)]
            if not hit.size:
                break
            row.append(360.0 * (hit[0] - t0) / (t1 - t0))
        if len(row) == len(others):
            rows.append(row)
    return np.array(rows, dtype=float).reshape(-1, len(others)) % 360.0


def phase_lags(t, y, since: float = 0.0) -> dict[str, float]:
    """Circular mean lag of RArm, LLeg, RLeg behind LArm after `since`, degrees in [0, 360)."""
    lags = cycle_lags(t, y, since)
    out = {}
    for i, limb in enumerate(LIMBS[1:]):
        if not lags.shape[0]:
            out[limb] = math.nan
            continue
        r = np.radians(lags[:, i])
        out[limb] = float(np.degrees(math.atan2(np.sin(r).mean(), np.cos(r).mean())) % 360.0)
    return out


def round_lag(lag: float, nd: int) -> float:
    """A lag in [0, 360) rounded to nd decimals and still in [0, 360): 359.96 → 0.0 at nd = 1."""
    return round(lag, nd) % 360.0


def circular_diff(a: float, b: float) -> float:
    """|a − b| on the circle, degrees in [0, 180]."""
    return abs((a - b + 180.0) % 360.0 - 180.0)


def lag_error(lags: dict[str, float], expected: dict[str, float]) -> float:
    """Largest circular deviation of lags from expected over the limbs in expected, degrees
    (NaN lags give NaN)."""
    errs = [circular_diff(lags[k], v) for k, v in expected.items()]
    return math.nan if any(math.isnan(e) for e in errs) else max(errs)
