"""Run summary from recorded arrays (pure): distance along the initial heading, lateral offset,
heading change (counter-clockwise positive), speeds, roll, phase lags."""

from __future__ import annotations

import math

import numpy as np

from crawld import phase


def heading(quat_xyzw: np.ndarray) -> np.ndarray:
    """Heading (rad) of the torso's forward x axis projected on the ground, per sample."""
    x, y, z, w = (quat_xyzw[:, i] for i in range(4))
    fx = 1 - 2 * (y * y + z * z)
    fy = 2 * (x * y + w * z)
    return np.arctan2(fy, fx)


def displacement(pos: np.ndarray, h0: float) -> tuple[np.ndarray, np.ndarray]:
    """Along-track and cross-track (left positive) positions relative to the start."""
    d = pos[:, :2] - pos[0, :2]
    c, s = math.cos(h0), math.sin(h0)
    return d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c


def summarize(t: np.ndarray, pose: np.ndarray, roll: np.ndarray, y: np.ndarray) -> dict:
    """t (N,), pose (N,7) torso world x,y,z,qx,qy,qz,qw, roll (N,) rad, y (N,4) CPG."""
    hd = np.unwrap(heading(pose[:, 3:7]))
    along, across = displacement(pose[:, :3], hd[0])
    dur = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    half = len(t) // 2
    t_half = float(t[-1] - t[half]) if len(t) > 1 else 0.0
    lags = phase.phase_lags(t, y, since=float(t[half])) if len(t) > 1 else {}
    return {
        "distance_m": round(float(along[-1]), 4),
        "lateral_m": round(float(across[-1]), 4),
        "speed_mps": round(float(along[-1]) / dur, 4) if dur > 0 else 0.0,
        "steady_speed_mps": round(float(along[-1] - along[half]) / t_half, 4) if t_half > 0 else 0.0,
        "heading_change_deg": round(math.degrees(hd[-1] - hd[0]), 3),
        "max_roll_deg": round(math.degrees(float(np.max(np.abs(roll)))), 3),
        "phase_lags_deg": {k: phase.round_lag(float(v), 2) for k, v in lags.items()},
    }
