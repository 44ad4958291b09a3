"""Heading and yaw rate from what a real NAO senses: the body-frame gyroscope and the IMU's
roll/pitch angles. Never the simulator's ground-truth pose. Pure (numpy state, dt passed in).

The crawl yaws back and forth within every cycle; a turn is what is left over a whole cycle, so
the rate and heading the steering loop sees are means over the last gait cycle. A gyro bias
integrates into heading drift: it is estimated while the robot is still (in posture, paused).
"""

from __future__ import annotations

import math

import numpy as np

from crawld.config import ImuConfig

MIN_COS_PITCH = 0.2  # beyond ±78° pitch the Euler yaw rate is ill-conditioned: clamp


def yaw_rate(gyro: np.ndarray, roll: float, pitch: float) -> float:
    """ZYX Euler kinematics: ψ̇ = (sinφ·ω_y + cosφ·ω_z) / cosθ (rad/s, counter-clockwise from
    above), the rate of the heading of the torso's x axis projected on the ground."""
    c = max(math.cos(pitch), MIN_COS_PITCH)
    return (math.sin(roll) * gyro[1] + math.cos(roll) * gyro[2]) / c


def _rot(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """ZYX: Rz(yaw)·Ry(pitch)·Rx(roll), the torso in the world as the IMU angles describe it."""
    cy, sy, cp, sp, cr, sr = (math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch),
                              math.cos(roll), math.sin(roll))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _exp(w: np.ndarray) -> np.ndarray:
    """Rotation by the rotation vector w (Rodrigues)."""
    a = float(np.linalg.norm(w))
    k = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if a < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + math.sin(a) / a * k + (1 - math.cos(a)) / (a * a) * (k @ k)


def heading_step(heading: float, prev_angle, gyro: np.ndarray, dt: float) -> float:
    """The heading after one gyro sample: the torso at the previous sample (its roll, pitch and
    this heading) turned by the sample's rotation vector gyro·dt, and the yaw of the result.
    Exact for a gyro that reads the mean body rate over dt (no Euler-rate linearisation, which
    drifts by degrees a minute under the crawl's roll and pitch oscillation)."""
    r = _rot(heading, float(prev_angle[1]), float(prev_angle[0])) @ _exp(gyro * dt)
    step = math.atan2(r[1, 0], r[0, 0]) - heading
    return heading + (step + math.pi) % (2 * math.pi) - math.pi


def cycle_period(omega_stance: float, omega_swing: float, speed: float) -> float:
    """The gait cycle, s: half a turn of the phase at each ω (eq 6), both scaled by speed."""
    s = max(speed, 1e-3)
    return math.pi / (omega_stance * s) + math.pi / (omega_swing * s)


class HeadingEstimator:
    """Integrated heading (rad) and its cycle means, from bias-corrected gyro samples."""

    def __init__(self, cfg: ImuConfig, dt: float):
        self.cfg, self.dt = cfg, dt
        self.bias = np.zeros(3)  # rad/s, body frame
        self.still_s = 0.0  # how long the bias has been averaged
        self.heading = 0.0  # rad, integrated since start (unwrapped)
        self.rate = 0.0  # rad/s, instantaneous (bias-corrected)
        self.rate_mean = 0.0  # rad/s, mean over the last window
        self.heading_mean = 0.0  # rad, mean over the last window (lags by window/2)
        self.window_s = dt
        n = max(2, int(math.ceil(cfg.window_max_s / dt)) + 1)
        self._ring = np.zeros(n)  # heading history, newest at _i
        self._i, self._filled = 0, 0
        self._angle = None  # roll, pitch of the previous sample

    def still(self, dq: np.ndarray, gyro: np.ndarray) -> bool:
        """Joints not moving and the gyro near its bias: samples to learn the bias from."""
        return bool(np.max(np.abs(dq)) < self.cfg.still_dq and np.max(np.abs(gyro - self.bias))
                    < math.radians(self.cfg.still_gyro_dps))

    def update(self, gyro: np.ndarray, imu_angle: np.ndarray, still: bool, window_s: float) -> None:
        dt = self.dt
        if still:  # running mean at first, then an exponential mean over bias_tau_s
            self.still_s += dt
            self.bias += (gyro - self.bias) * (dt / min(self.still_s, self.cfg.bias_tau_s))
        prev = self._angle if self._angle is not None else imu_angle
        h = heading_step(self.heading, prev, gyro - self.bias, dt)
        self._angle = np.array(imu_angle, dtype=float)
        self.rate, self.heading = (h - self.heading) / dt, h
        ring = self._ring
        self._i = (self._i + 1) % len(ring)
        ring[self._i] = self.heading
        self._filled = min(self._filled + 1, len(ring))
        n = max(1, min(int(round(window_s / dt)), self._filled - 1))
        self.window_s = n * dt
        back = ring[(self._i - n) % len(ring)]
        self.rate_mean = (self.heading - back) / self.window_s if self._filled > 1 else 0.0
        idx = (self._i - np.arange(n)) % len(ring)
        self.heading_mean = float(ring[idx].mean())
