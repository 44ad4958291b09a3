"""Safety limits applied to every joint command, whatever produced it. Pure functions."""

from __future__ import annotations

import math

import numpy as np

from crawld import robot
from crawld.config import SafetyConfig


def slew_step(dt: float, scale: float) -> np.ndarray:
    """Largest per-tick change of each joint target: a fraction of NAO's max joint speed."""
    return robot.VELOCITY * scale * dt


def limit(q_new: np.ndarray, q_prev: np.ndarray, max_step: np.ndarray) -> np.ndarray:
    """q_new moved at most max_step from q_prev, then clipped into NAO's joint range.
    (minimum/maximum rather than np.clip: a quarter of the cost on 26 values, every tick.)"""
    step = np.minimum(np.maximum(q_new - q_prev, -max_step), max_step)
    return np.minimum(np.maximum(q_prev + step, robot.LOWER), robot.UPPER)


def fallen(imu_angle: np.ndarray, cfg: SafetyConfig, roll_margin: float = 1.0) -> str:
    """'' when the torso is within limits, else the reason. roll_margin < 1 tightens the roll
    limit (hysteresis: upright again only well inside it)."""
    roll, pitch = math.degrees(imu_angle[0]), math.degrees(imu_angle[1])
    if abs(roll) > cfg.max_roll_deg * roll_margin:
        return f"torso roll {roll:.1f}° beyond ±{cfg.max_roll_deg * roll_margin:.1f}°"
    if not cfg.min_pitch_deg <= pitch <= cfg.max_pitch_deg:
        return f"torso pitch {pitch:.1f}° outside [{cfg.min_pitch_deg:g}°, {cfg.max_pitch_deg:g}°]"
    return ""
