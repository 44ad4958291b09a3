"""Run summary from recorded arrays (pure): distance along the initial heading, lateral offset,
heading change and yaw rate (counter-clockwise positive, over whole gait cycles), speeds, roll,
phase lags, the torso's limit-cycle variation (Fig 9)."""

from __future__ import annotations

import math

import numpy as np

from crawld.core import phase, stability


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


def cycle_heading(t: np.ndarray, hd: np.ndarray, y0: np.ndarray, half: int) -> tuple[float, float]:
    """(final heading, mean yaw rate over the second half), rad and rad/s, free of the crawl's
    own yaw oscillation (±5° within every cycle, more at high cadence): the rate is the
    least-squares slope of the heading over the second half, the final heading the mean over
    the last gait cycle (LArm's period) carried forward by half a cycle at that rate. Without a
    cycle (no oscillation), the last sample."""
    span = float(t[-1] - t[half])
    if span <= 0:
        return float(hd[-1]), 0.0
    rate = float(np.polyfit(t[half:] - t[half], hd[half:], 1)[0]) if len(t) - half > 2 else 0.0
    p = phase.period(t, y0, since=float(t[half]))
    if not (math.isfinite(p) and 0 < p < span):
        return float(hd[-1]), rate
    end = t >= t[-1] - p
    return float(hd[end].mean()) + rate * p / 2, rate


def path_speed(t: np.ndarray, pos: np.ndarray, y0: np.ndarray, half: int) -> float:
    """Speed along the path over the second half, m/s: the torso's displacement from one gait
    cycle to the next (at LArm's swing onsets, so the sway within a cycle does not count),
    summed. Unlike the steady speed along the initial heading, it means the same while turning."""
    on = phase.swing_onsets(t, y0)
    on = on[on >= t[half]]
    if on.size < 2:
        return 0.0
    xy = np.stack([np.interp(on, t, pos[:, k]) for k in (0, 1)], axis=1)
    return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)) / (on[-1] - on[0]))


def summarize(t: np.ndarray, pose: np.ndarray, roll: np.ndarray, y: np.ndarray) -> dict:
    """t (N,), pose (N,7) torso world x,y,z,qx,qy,qz,qw, roll (N,) rad, y (N,4) CPG."""
    hd = np.unwrap(heading(pose[:, 3:7]))
    along, across = displacement(pose[:, :3], hd[0])
    dur = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    half = len(t) // 2
    t_half = float(t[-1] - t[half]) if len(t) > 1 else 0.0
    lags = phase.phase_lags(t, y, since=float(t[half])) if len(t) > 1 else {}
    h_end, rate = cycle_heading(t, hd, y[:, 0], half) if len(t) > 2 else (hd[-1], 0.0)
    return {
        "distance_m": round(float(along[-1]), 4),
        "lateral_m": round(float(across[-1]), 4),
        "speed_mps": round(float(along[-1]) / dur, 4) if dur > 0 else 0.0,
        "steady_speed_mps": round(float(along[-1] - along[half]) / t_half, 4) if t_half > 0 else 0.0,
        "path_speed_mps": round(path_speed(t, pose[:, :3], y[:, 0], half), 4) if len(t) > 2 else 0.0,
        "heading_change_deg": round(math.degrees(h_end - hd[0]), 3),
        "yaw_rate_dps": round(math.degrees(rate), 4),
        "max_roll_deg": round(math.degrees(float(np.max(np.abs(roll)))), 3),
        "phase_lags_deg": {k: phase.round_lag(float(v), 2) for k, v in lags.items()},
    }


def limit_cycle_variation(t: np.ndarray, pitch: np.ndarray, roll: np.ndarray,
                          y0: np.ndarray) -> dict:
    """Pitch and roll limit-cycle variation (crawld.core.stability) cut at LArm's swing onsets
    after min(10 s, a third of the run); None each under two whole cycles (stalled, fallen) or
    for a flat mean cycle (no size to compare the spread with: JSON has no infinity)."""
    try:
        lc = stability.limit_cycle(t, pitch, roll, onsets=phase.swing_onsets(t, y0),
                                   skip_s=min(10.0, float(t[-1] - t[0]) / 3))
    except ValueError:
        return {"pitch_variation": None, "roll_variation": None}
    return {f"{k}_variation": v if math.isfinite(v := lc[f"{k}_variation"]) else None
            for k in ("pitch", "roll")}


def odometry(pose: np.ndarray, odom_xy: np.ndarray) -> dict:
    """The odometry judged against the simulator's pose (evaluation only: the odometry never
    sees it). odom_xy (N, 2) in the odom frame (the first sample's torso, its heading 0), NaN
    for a robot without odometry. odom_distance_m: how far the odometry says the torso got from
    its start; odom_error_m: how far its final position is from the true one."""
    if len(pose) < 1 or not np.all(np.isfinite(odom_xy[-1])):
        return {"odom_distance_m": None, "odom_error_m": None}
    h0 = float(heading(pose[:1, 3:7])[0])
    along, across = displacement(pose[:, :3], h0)  # the truth in the odom frame's axes
    err = math.hypot(float(odom_xy[-1, 0] - along[-1]), float(odom_xy[-1, 1] - across[-1]))
    return {"odom_distance_m": round(float(np.hypot(*odom_xy[-1])), 4),
            "odom_error_m": round(err, 4)}
