"""Heading and yaw rate from what a real NAO senses: the body-frame gyroscope and the IMU's
roll/pitch angles. Never the simulator's ground-truth pose. Pure (numpy state, dt passed in).

`heading_step` and `window_mean` are the readable definitions; the estimator runs each sample
through `_sample`, a numba kernel of the same maths (the numpy version allocated a dozen small
arrays per tick, ≈ 1/3 of the control tick: docs/benchmarks.md "Control tick").
tests/test_heading_kernel.py checks the two against each other.

The crawl yaws back and forth within every cycle; a turn is what is left over a whole cycle, so
the rate and heading the steering loop sees are means over the last gait cycle. A gyro bias
integrates into heading drift: it is estimated while the robot is still (in posture, paused).
"""

from __future__ import annotations

import logging
import math

import numpy as np
from crawld.core.jit import njit

from crawld.config import ImuConfig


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


def window_mean(ring: np.ndarray, i: int, n: int) -> float:
    """Mean of the n newest entries of the ring buffer whose newest entry is at i."""
    idx = (i - np.arange(n)) % len(ring)
    return float(ring[idx].mean())


STACK = 64  # rows of the pairwise sum's work stack: 2 per halving, enough for 2**31 entries


@njit(cache=True)
def _block_sum(a, lo, n):
    """NumPy's pairwise_sum (numpy/_core/src/umath/loops_utils.h.src) of a[lo:lo+n], n ≤ 128:
    below 8 a plain loop, else 8 interleaved partial sums, combined as a tree, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def _pairwise_sum(a, n, stack, values):
    """NumPy's float64 add.reduce of a[:n], so that the mean is ndarray.mean()'s bit for bit:
    spans above 128 are halved (on a multiple of 8) and the halves' sums added. NumPy recurses;
    numba's cache cannot load recursive functions, so this walks the same tree with an explicit
    stack (rows: start, length, 0 = sum this span / 1 = add the two sums above)."""
    top, nv = 0, 0
    stack[0, 0], stack[0, 1], stack[0, 2] = 0, n, 0
    while top >= 0:
        lo, m, kind = stack[top, 0], stack[top, 1], stack[top, 2]
        top -= 1
        if kind == 1:
            nv -= 1
            values[nv - 1] = values[nv - 1] + values[nv]
        elif m <= 128:
            values[nv] = _block_sum(a, lo, m)
            nv += 1
        else:
            m2 = m // 2
            m2 -= m2 % 8
            top += 1
            stack[top, 0], stack[top, 1], stack[top, 2] = 0, 0, 1  # then add them
            top += 1
            stack[top, 0], stack[top, 1], stack[top, 2] = lo + m2, m - m2, 0  # right half
            top += 1
            stack[top, 0], stack[top, 1], stack[top, 2] = lo, m2, 0  # left half first
    return values[0]


@njit(cache=True)
def _window_mean(ring, i, n, scratch, stack, values):
    """window_mean, compiled: the n newest entries gathered newest first into scratch."""
    m = ring.shape[0]
    for k in range(n):
        scratch[k] = ring[(i - k) % m]
    return (0.0 + _pairwise_sum(scratch, n, stack, values)) / n


@njit(cache=True)
def _heading_step(heading, roll, pitch, w0, w1, w2):
    """heading_step for the rotation vector w = gyro·dt, compiled: only the first column of
    _rot(…) @ _exp(w) is needed for the yaw. Agrees with the numpy version to rounding (its
    norm and 3×3 products go through BLAS, which sums in its own order)."""
    cy, sy, cp, sp = math.cos(heading), math.sin(heading), math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    r00, r01, r02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    r10, r11, r12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    a = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    # column 0 of K = [w]× is (0, w2, −w1); of K·K it is (−w2² − w1², w0·w1, w0·w2)
    if a < 1e-12:
        e0, e1, e2 = 1.0, w2, -w1
    else:
        s, c = math.sin(a) / a, (1 - math.cos(a)) / (a * a)
        e0 = 1.0 + c * (-w2 * w2 - w1 * w1)
        e1 = s * w2 + c * (w0 * w1)
        e2 = s * -w1 + c * (w0 * w2)
    x = r00 * e0 + r01 * e1 + r02 * e2
    y = r10 * e0 + r11 * e1 + r12 * e2
    step = math.atan2(y, x) - heading
    return heading + (step + math.pi) % (2 * math.pi) - math.pi


@njit(cache=True)
def _sample(heading, roll, pitch, gyro, bias, dt, ring, i, n, scratch, stack, values):
    """One estimator sample: the new heading (from the previous sample's roll and pitch and the
    bias-corrected gyro) stored at ring[i]; returns it, the entry n back, and the mean of the
    n newest."""
    h = _heading_step(heading, roll, pitch, (gyro[0] - bias[0]) * dt, (gyro[1] - bias[1]) * dt,
                      (gyro[2] - bias[2]) * dt)
    ring[i] = h
    return h, ring[(i - n) % ring.shape[0]], _window_mean(ring, i, n, scratch, stack, values)


def cycle_period(omega_stance: float, omega_swing: float, speed: float) -> float:
    """The gait cycle, s: half a turn of the phase at each ω (eq 6), both scaled by speed."""
    s = max(speed, 1e-3)
    return math.pi / (omega_stance * s) + math.pi / (omega_swing * s)


class GaitCycle:
    """The gait cycle, s, as the CPG runs it: the time between LArm's stance onsets (its y
    crossing 0 upward; feedback stretches the cycle eq 6 alone predicts), eq 6's period until
    two onsets have been seen or while the CPG stands still."""

    def __init__(self):
        self.t, self.y0, self.onset, self.period = 0.0, 0.0, None, None
        self.new = False  # did the last update start a cycle?

    def update(self, dt: float, y_larm: float, speed: float, omega_stance: float,
               omega_swing: float) -> float:
        self.t += dt
        self.new = self.y0 <= 0.0 < y_larm and speed > 0
        if self.new:
            if self.onset is not None:
                self.period = self.t - self.onset
            self.onset = self.t
        self.y0 = y_larm
        if self.period is None or speed <= 0:
            return cycle_period(omega_stance, omega_swing, speed)
        return self.period


def window_s(period: float, cfg: ImuConfig) -> float:
    """The span of the heading means: whole gait cycles, at least imu.window_cycles of them and
    at least imu.window_min_s (a fast crawl lurches: one short cycle is too noisy)."""
    return period * max(cfg.window_cycles, math.ceil(cfg.window_min_s / period - 1e-9))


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
        # the mean's work space, so that a sample allocates nothing
        self._scratch, self._stack, self._values = (np.zeros(n), np.zeros((STACK, 3), np.int64),
                                                    np.zeros(STACK))
        self._i, self._filled = 0, 0
        self._angle = None  # (roll, pitch) of the previous sample
        # compile, or load from numba's cache, now rather than on the first control tick
        _sample(0.0, 0.0, 0.0, np.zeros(3), np.zeros(3), dt, np.zeros(n), 1, 1, self._scratch,
                self._stack, self._values)

    def still(self, dq: np.ndarray, gyro: np.ndarray) -> bool:
        """Joints not moving and the gyro near its bias: samples to learn the bias from."""
        return bool(np.max(np.abs(dq)) < self.cfg.still_dq and np.max(np.abs(gyro - self.bias))
                    < math.radians(self.cfg.still_gyro_dps))

    def update(self, gyro: np.ndarray, imu_angle: np.ndarray, still: bool, window_s: float,
               periods: int = 1) -> None:
        """One sample that stands for `periods` sample periods of robot time (a late tick: the
        gyro is held over the gap, the ring keeps one entry per period)."""
        for _ in range(periods):
            self._one(gyro, imu_angle, still, window_s)

    def _one(self, gyro: np.ndarray, imu_angle: np.ndarray, still: bool, window_s: float) -> None:
        dt = self.dt
        if still:  # running mean at first, then an exponential mean over bias_tau_s
            self.still_s += dt
            self.bias += (gyro - self.bias) * (dt / min(self.still_s, self.cfg.bias_tau_s))
        prev = self._angle if self._angle is not None else (float(imu_angle[0]),
                                                            float(imu_angle[1]))
        ring = self._ring
        i = self._i = (self._i + 1) % len(ring)
        self._filled = min(self._filled + 1, len(ring))
        n = max(1, min(int(round(window_s / dt)), self._filled - 1))
        h, back, mean = _sample(self.heading, prev[0], prev[1], gyro, self.bias, dt, ring, i, n,
                                self._scratch, self._stack, self._values)
        self._angle = (float(imu_angle[0]), float(imu_angle[1]))
        self.rate, self.heading = (h - self.heading) / dt, h
        self.window_s = n * dt
        self.rate_mean = (h - back) / self.window_s if self._filled > 1 else 0.0
        self.heading_mean = mean


def calibrated(est: "HeadingEstimator", held_s: float) -> bool:
    """In the posture, still: has the gyro bias been averaged imu.calibrate_s yet? (A robot
    that never keeps still goes on after 3 × calibrate_s with the bias it has, and says so.)"""
    need = est.cfg.calibrate_s
    if est.still_s >= need:
        return True
    if held_s >= 3 * need:
        logging.getLogger("crawld.controller").warning(
            "gyro bias from %.1f s still, not %.1f s: the heading will drift", est.still_s, need)
        return True
    return False
