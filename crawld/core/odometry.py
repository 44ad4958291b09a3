"""Odometry from what the robot senses (REP 105's `odom` frame): x, y from the stance limbs'
kinematics, yaw from the gyro heading. Never the simulator's ground-truth pose. Pure (numpy
state; the caller passes the joint-angle kinematics, contacts, IMU angles, heading and dt).

While a hand or knee is planted, the point of it that touches the floor stays where it is, so
the torso moves opposite to that point as seen from the torso: with W the torso's rotation in
the world (heading from the gyro, roll and pitch from the IMU) and p the contact point in the
torso frame (forward kinematics of the measured joint angles),

    torso displacement = −(W·p − W′·p′)        (′: the previous sample)

on the plane. The contacts are spheres (fist, knee pad) that roll as the limb pitches over
them: p is the material point of the sphere at the bottom now, followed back to where it was
one sample before (a rolling sphere's lowest point does not slip; its centre moves r·θ).
Each planted limb gives an estimate. A planted limb slips most as it lands and as it lifts
off (measured on the simulated NAO: docs/gait.md "Odometry"), so the estimates are averaged
with a weight that peaks early in mid-stance (`stance_weight`): where the support is firmest.
No planted limb, no translation.

`displacement` and `stance_weight` are the readable definitions; `Odometry.update` runs each
sample through `_step`, a numba kernel of the same maths (the numpy version cost ≈ 1 ms a tick
on this shared box, a dozen small-array operations), and tests/test_odometry_core.py checks the
two against each other.
"""

from __future__ import annotations

import math

import numpy as np
from crawld.core.jit import njit

from crawld.core.heading import _rot


def world_rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """The torso's orientation in the world: ZYX, as the IMU angles and the heading say."""
    return _rot(yaw, pitch, roll)


def contact_points(frames: np.ndarray, radii: np.ndarray, down: np.ndarray) -> np.ndarray:
    """(k, 3) torso-frame lowest points of k contact spheres: frames (k, 4, 4) centred on the
    spheres, down the unit vector pointing at the floor in the torso frame."""
    return frames[:, :3, 3] + radii[:, None] * down


def displacement(frames: np.ndarray, prev_frames: np.ndarray, radii: np.ndarray,
                 w: np.ndarray, w_prev: np.ndarray) -> np.ndarray:
    """(k, 2) torso displacement on the plane that each contact, if planted over the sample,
    implies: the material point at the bottom of each sphere now (link coordinates), where the
    previous sample's kinematics put it, and −(W·p − W′·p′)."""
    down = -w[2]  # the world's −z in the torso frame (W's last row is the world z in torso)
    off = radii[:, None] * down  # sphere centre → lowest point, torso frame
    rot, rot_prev = frames[:, :3, :3], prev_frames[:, :3, :3]
    local = np.einsum("kji,kj->ki", rot, off)  # the same material point in the link frame
    p = frames[:, :3, 3] + off
    p_prev = prev_frames[:, :3, 3] + np.einsum("kij,kj->ki", rot_prev, local)
    return -(p @ w.T - p_prev @ w_prev.T)[:, :2]


# The stance phase θ = atan2(y, x) runs 0 (touch-down, x = +1) → π (lift-off, x = −1); the
# hands and knees of the simulated NAO barely slip between θ ≈ 0.9 and 1.8 and slip by up to
# their whole stroke outside it (docs/gait.md "Odometry"): a Gaussian window over that span.
STANCE_CENTRE = 1.2  # rad
STANCE_WIDTH = 0.25  # rad
FLOOR_WEIGHT = 1e-9  # a planted limb outside the window still counts when no other is planted


def stance_weight(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """How much each limb's estimate counts, from its CPG cell's phase (x, y): 0 in swing."""
    theta = np.arctan2(y, x)
    w = np.exp(-((theta - STANCE_CENTRE) / STANCE_WIDTH) ** 2) + FLOOR_WEIGHT
    return np.where(y > 0, w, 0.0)


def stance_weight1(x: float, y: float) -> float:
    """stance_weight of one limb, in plain floats (per limb, per control tick)."""
    if not y > 0:
        return 0.0
    return math.exp(-((math.atan2(y, x) - STANCE_CENTRE) / STANCE_WIDTH) ** 2) + FLOOR_WEIGHT


@njit(cache=True)
def _rotation(yaw, pitch, roll, out):
    """world_rotation into out (3, 3)."""
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    out[0, 0], out[0, 1], out[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    out[1, 0], out[1, 1], out[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    out[2, 0], out[2, 1], out[2, 2] = -sp, cp * sr, cp * cr


@njit(cache=True)
def _step(frames, prev, radii, weight, weight_prev, w, w_prev, out):
    """The weighted mean of `displacement` over the limbs planted at both samples into out[:2];
    returns the weights' sum (0: none planted, out untouched)."""
    total, dx, dy = 0.0, 0.0, 0.0
    for k in range(frames.shape[0]):
        if not (weight[k] > 0.0 and weight_prev[k] > 0.0):
            continue
        r = radii[k]
        off = np.empty(3)  # sphere centre → lowest point (the world's −z), torso frame
        for i in range(3):
            off[i] = -r * w[2, i]
        local = np.empty(3)  # the same material point in the link frame: Rᵀ·off
        for j in range(3):
            local[j] = frames[k, 0, j] * off[0] + frames[k, 1, j] * off[1] + frames[k, 2, j] * off[2]
        p, p_prev = np.empty(3), np.empty(3)  # now, and where the old R put it
        for i in range(3):
            p[i] = frames[k, i, 3] + off[i]
            p_prev[i] = prev[k, i, 3] + (prev[k, i, 0] * local[0] + prev[k, i, 1] * local[1]
                                         + prev[k, i, 2] * local[2])
        ex = -((w[0, 0] * p[0] + w[0, 1] * p[1] + w[0, 2] * p[2])
               - (w_prev[0, 0] * p_prev[0] + w_prev[0, 1] * p_prev[1] + w_prev[0, 2] * p_prev[2]))
        ey = -((w[1, 0] * p[0] + w[1, 1] * p[1] + w[1, 2] * p[2])
               - (w_prev[1, 0] * p_prev[0] + w_prev[1, 1] * p_prev[1] + w_prev[1, 2] * p_prev[2]))
        dx += weight[k] * ex
        dy += weight[k] * ey
        total += weight[k]
    if total > 0.0:
        out[0], out[1] = dx / total, dy / total
    return total


class Odometry:
    """x, y (m), yaw (rad) of the torso in the odom frame (where it started, heading 0 as the
    gyro's), and the body-frame speed vx (m/s) and yaw rate wz (rad/s) over the last window."""

    def __init__(self, radii, dt: float, window_max_s: float = 20.0):
        self.radii = np.asarray(radii, dtype=float)
        self.dt = dt
        self.x = self.y = self.yaw = 0.0
        self.vx = self.wz = 0.0
        self.distance = 0.0  # path length, m
        k = len(self.radii)  # the previous sample's frames, W and weights; this one's W
        self._frames, self._weight = np.zeros((k, 4, 4)), np.zeros(k)
        self._w, self._w_prev, self._d = np.eye(3), np.eye(3), np.zeros(2)
        self._started = False
        n = max(2, int(math.ceil(window_max_s / dt)) + 1)
        self._ring = np.zeros((n, 3))  # (x, y, yaw) history, newest at _i
        self._i, self._filled = 0, 0

    def reset(self) -> None:
        """Start again at the origin (a robot restarted under us)."""
        self.__init__(self.radii, self.dt, (len(self._ring) - 1) * self.dt)

    def update(self, frames: np.ndarray, weight: np.ndarray, roll: float, pitch: float,
               heading: float, window_s: float) -> None:
        """One sample: frames (k, 4, 4) of the contact spheres (Robot.contact_points of the
        measured joints), weight (k,) how much each counts, 0 for a limb not planted (bools
        work: all planted limbs alike), the IMU's roll and pitch and the gyro heading (rad);
        window_s the span of vx and wz (the gait cycle's, as the heading's rate)."""
        weight = np.asarray(weight, dtype=float)
        self._w, self._w_prev = self._w_prev, self._w
        _rotation(heading, pitch, roll, self._w)
        # a limb counts only if planted at both samples (over the whole sample)
        if self._started and _step(frames, self._frames, self.radii, weight, self._weight,
                                   self._w, self._w_prev, self._d) > 0.0:
            dx, dy = float(self._d[0]), float(self._d[1])
            self.x += dx
            self.y += dy
            self.distance += math.hypot(dx, dy)
        self.yaw, self._started = heading, True
        np.copyto(self._frames, frames)
        np.copyto(self._weight, weight)
        self._window(window_s)

    def _window(self, window_s: float) -> None:
        ring = self._ring
        i = self._i = (self._i + 1) % len(ring)
        ring[i] = self.x, self.y, self.yaw
        self._filled = min(self._filled + 1, len(ring))
        n = max(1, min(int(round(window_s / self.dt)), self._filled - 1))
        if self._filled < 2:
            return
        back = ring[(i - n) % len(ring)]
        span = n * self.dt
        mid = 0.5 * (back[2] + self.yaw)  # the window's mean heading: vx is along the body
        self.vx = ((self.x - back[0]) * math.cos(mid) + (self.y - back[1]) * math.sin(mid)) / span
        self.wz = (self.yaw - back[2]) / span

    def as_dict(self) -> dict:
        return {"x": round(self.x, 4), "y": round(self.y, 4),
                "yaw_deg": round(math.degrees(self.yaw), 3), "vx": round(self.vx, 4),
                "wz": round(self.wz, 5)}
