"""Whole-body limit cycle of torso pitch and roll (paper §IV, Fig 9).

The paper argues stability from pitch and roll staying on one closed orbit cycle after cycle.
Here that is measured: the run after a transient is cut into gait cycles (at given swing onsets,
e.g. LArm's, or at a fixed period), each cycle is resampled to M points of cycle phase, and the
spread of the cycles around their mean is compared with the size of the mean cycle:

    variation = RMS(cycle − mean cycle) / RMS(mean cycle − its mean)

≈ 0 for a clean limit cycle, ≈ 1 or more when cycles do not repeat (drift, chaos, noise only).
Pure numpy; no I/O.
"""

from __future__ import annotations

import numpy as np


def _bounds(t: np.ndarray, onsets, period, skip_s: float) -> np.ndarray:
    t0, t1 = t[0] + skip_s, t[-1]
    if (onsets is None) == (period is None):
        raise ValueError("limit_cycle: give exactly one of onsets (times, s) or period (s)")
    if period is not None:
        if not np.isfinite(period) or period <= 0:
            raise ValueError(f"period = {period!r}: allowed: finite > 0 s")
        return t0 + period * np.arange(int((t1 - t0) // period) + 1)
    b = np.asarray(onsets, dtype=float).ravel()
    if not np.all(np.isfinite(b)) or np.any(np.diff(b) <= 0):
        raise ValueError("onsets: allowed: finite, strictly increasing times (s)")
    return b[(b >= t0) & (b <= t1)]


def _series(name: str, v, n: int) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name}: allowed: 1-D array of the same length as t ({n}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: allowed: finite values")
    return a


def variation(cycles: np.ndarray) -> float:
    """RMS spread of cycles (K, M) about their mean over the RMS amplitude of the mean cycle."""
    mean = cycles.mean(axis=0)
    spread = float(np.sqrt(np.mean((cycles - mean) ** 2)))
    amp = float(np.sqrt(np.mean((mean - mean.mean()) ** 2)))
    if amp == 0.0:
        return 0.0 if spread == 0.0 else float("inf")
    return spread / amp


def limit_cycle(t, pitch, roll, onsets=None, period=None, skip_s: float = 10.0,
                samples: int = 100) -> dict:
    """Cycle-by-cycle pitch and roll after skip_s, cut at onsets (s) or every period (s).

    Returns {"bounds": (K+1,) cycle start/end times, "period_s": mean cycle length,
    "phase": (M,) in [0, 1), "pitch_cycles"/"roll_cycles": (K, M), "pitch_mean"/"roll_mean":
    (M,), "pitch_variation"/"roll_variation": float}. Units are those of pitch and roll.
    ValueError when the input is malformed or fewer than 2 whole cycles follow skip_s."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("t: allowed: 1-D, finite, strictly increasing times (s), ≥ 2 samples")
    pitch = _series("pitch", pitch, t.size)
    roll = _series("roll", roll, t.size)
    if not np.isfinite(skip_s) or skip_s < 0:
        raise ValueError(f"skip_s = {skip_s!r}: allowed: finite >= 0 s")
    if int(samples) != samples or samples < 4:
        raise ValueError(f"samples = {samples!r}: allowed: integer >= 4")
    b = _bounds(t, onsets, period, skip_s)
    if b.size < 3:
        raise ValueError(f"limit_cycle: {max(b.size - 1, 0)} whole cycle(s) after skip_s = "
                         f"{skip_s} s; allowed: >= 2 (record longer or skip less)")
    phase = np.arange(samples) / samples
    at = b[:-1, None] + phase[None, :] * np.diff(b)[:, None]  # (K, M) sample times
    out = {"bounds": b, "period_s": float(np.mean(np.diff(b))), "phase": phase}
    for name, v in (("pitch", pitch), ("roll", roll)):
        cycles = np.interp(at, t, v)
        out[f"{name}_cycles"] = cycles
        out[f"{name}_mean"] = cycles.mean(axis=0)
        out[f"{name}_variation"] = variation(cycles)
    return out
