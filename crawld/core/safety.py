"""Safety limits applied to every joint command, whatever produced it. Pure functions."""

from __future__ import annotations

import math

import numpy as np

from crawld.config import SafetyConfig


def slew_step(robot, dt: float, scale: float) -> np.ndarray:
    """Largest per-tick change of each joint target: a fraction of the robot's max joint speed
    (robot: a crawld.robots.Robot, as every robot-specific argument of the core)."""
    return robot.velocity * scale * dt


class SlewSteps:
    """slew_step for one robot, computed once per (dt, scale): a few whole periods in practice,
    bounded anyway (the controller asks every tick)."""

    def __init__(self, robot):
        self.robot, self._cache = robot, {}

    def __call__(self, dt: float, scale: float) -> np.ndarray:
        step = self._cache.get((dt, scale))
        if step is None:
            if len(self._cache) > 16:
                self._cache.clear()
            step = self._cache[(dt, scale)] = slew_step(self.robot, dt, scale)
        return step


def limit(robot, q_new: np.ndarray, q_prev: np.ndarray, max_step: np.ndarray) -> np.ndarray:
    """q_new moved at most max_step from q_prev, then clipped into the robot's joint range.
    (minimum/maximum rather than np.clip: a quarter of the cost on 26 values, every tick.)"""
    step = np.minimum(np.maximum(q_new - q_prev, -max_step), max_step)
    return np.minimum(np.maximum(q_prev + step, robot.lower), robot.upper)


def up_vector(imu_angle) -> np.ndarray:
    """Gravity's "up" in the torso frame from the IMU angles AngleX (roll φ) and AngleY (pitch θ),
    read as ZYX Euler angles (yaw, then pitch, then roll) as NAO and the sim report them:
    u = (−sin θ, sin φ·cos θ, cos φ·cos θ). Yaw does not enter."""
    return np.array(_up(float(imu_angle[0]), float(imu_angle[1])))


def _up(roll: float, pitch: float) -> tuple[float, float, float]:
    # as floats: tilts() runs every tick, and three floats cost less than an array
    c = math.cos(pitch)
    return -math.sin(pitch), math.sin(roll) * c, math.cos(roll) * c


def tilts(imu_angle) -> tuple[float, float]:
    """(lateral, forward) tilt of the torso, degrees.

    lateral = asin(u_y): the elevation of the torso's left-right axis above the horizontal,
    positive with the left side up. It is the roll that matters for falling on a side, and is
    well defined at any pitch (Euler roll is not: at the crawl's 57° pitch a 40° Euler roll is
    only 20° of lateral tilt, and lying prone at 90° pitch the Euler roll is arbitrary).
    forward = atan2(−u_x, u_z): the torso pitched forward about its lateral axis, 0 upright,
    57° on hands and knees, 90° lying on the belly, beyond 90° head-down. As
    u = (−cos(lat)·sin(fwd), sin(lat), cos(lat)·cos(fwd)) the two are independent: tipping
    sideways (about the world's forward axis) changes only the lateral tilt. Unrolled it
    is the IMU pitch θ; past 90° it carries on where θ folds back (head-down 18° beyond prone
    reads θ = 72°, φ = 180°: forward = 108°)."""
    ux, uy, uz = _up(float(imu_angle[0]), float(imu_angle[1]))
    lateral = math.degrees(math.asin(max(-1.0, min(1.0, uy))))
    forward = math.degrees(math.atan2(-ux, uz))
    return lateral, forward


def fallen(imu_angle: np.ndarray, cfg: SafetyConfig, roll_margin: float = 1.0,
           lying: bool = False) -> str:
    """'' when the torso is within limits, else the reason. roll_margin < 1 tightens the
    lateral limit (hysteresis: upright again only well inside it). lying: the robot is meant to
    be on its belly (rest, getting up): no upper limit on the forward tilt; the lateral tilt
    and the lower pitch limit (on its back) still apply."""
    lateral, forward = tilts(imu_angle)
    limit = cfg.max_roll_deg * roll_margin
    if abs(lateral) > limit:
        return f"torso lateral tilt {lateral:.1f}° beyond ±{limit:.1f}°"
    if forward < cfg.min_pitch_deg or (not lying and forward > cfg.max_pitch_deg):
        hi = "" if lying else f"{cfg.max_pitch_deg:g}°"
        return f"torso pitch {forward:.1f}° outside [{cfg.min_pitch_deg:g}°, {hi or '…'}]"
    return ""


def prone(imu_angle: np.ndarray, cfg: SafetyConfig) -> bool:
    """Lying on the belly: pitched forward beyond the crawl's limit (max_pitch_deg)."""
    return tilts(imu_angle)[1] > cfg.max_pitch_deg
