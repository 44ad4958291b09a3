"""Where the NAO touches the floor when it crawls, from its joint angles: the torso-frame pose of
the fist and knee-pad spheres (the collision spheres of description/nao.urdf), for odometry
(crawld.core.odometry through Robot.contact_points).

`contact_frames_reference` is the readable definition (kinematics.joint_frames); the odometry
asks every control tick, and joint_frames builds ~60 small 4×4 products (≈ 0.6–1.7 ms here),
so `contact_points` is a numba kernel of the same chains, only the four that touch.
tests/test_odometry_seam.py checks the two against each other.
"""

from __future__ import annotations

import math

import numpy as np
from crawld.core.jit import njit

from crawld.robots.nao import kinematics as k
from crawld.robots.nao.joints import INDEX

NAMES = ("LHand", "RHand", "LKnee", "RKnee")  # crawld.link.protocol CONTACT_BITS names
FIST_RADIUS, KNEE_RADIUS = 0.022, 0.03  # m, the URDF's collision spheres
RADII = np.array([FIST_RADIUS, FIST_RADIUS, KNEE_RADIUS, KNEE_RADIUS])
RADII.flags.writeable = False

# the joints of the chains, per side: arm (5), then leg (4), as the kernel reads them
_CHAIN = ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw",
          "HipYawPitch", "HipRoll", "HipPitch", "KneePitch")
_IDX = np.array([[INDEX[s + j] for j in _CHAIN] for s in "LR"], dtype=np.int64)
_IDX.flags.writeable = False
# link offsets, m, in the kernel's order (literals of kinematics.py, passed as an argument:
# numba freezes globals into its cache)
_OFF = np.array([k.ShoulderOffsetY, k.ShoulderOffsetZ, k.UpperArmLength, k.ElbowOffsetY,
                 k.LowerArmLength, k.HandOffsetX, k.HandOffsetZ, k.HipOffsetY, k.HipOffsetZ,
                 k.ThighLength])


def contact_frames_reference(q: np.ndarray) -> np.ndarray:
    """(4, 4, 4): torso-frame pose of each contact sphere in NAMES order, its origin the
    sphere's centre, its rotation the link's that carries it."""
    f = k.joint_frames(q)
    out = np.zeros((4, 4, 4))
    for i, s in enumerate("LR"):
        fist = f[s + "WristYaw"].copy()
        fist[:3, 3] = (fist @ np.array([k.HandOffsetX, 0, -k.HandOffsetZ, 1.0]))[:3]
        out[i], out[2 + i] = fist, f[s + "KneePitch"]  # the knee pad is centred on the joint
    return out


@njit(cache=True, inline="always")
def _mul(a, b):
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
    return out


@njit(cache=True, inline="always")
def _rot(axis, a):
    c, s = math.cos(a), math.sin(a)
    r = np.eye(3)
    i, j = (1, 2) if axis == 0 else (2, 0) if axis == 1 else (0, 1)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


@njit(cache=True, inline="always")
def _move(p, r, x, y, z):
    """p + r·(x, y, z), in place."""
    for i in range(3):
        p[i] += r[i, 0] * x + r[i, 1] * y + r[i, 2] * z


@njit(cache=True)
def _frames(q, idx, off, out):
    sy_off, sz_off, upper, elbow_y, lower, hand_x, hand_z, hip_y, hip_z, thigh = (
        off[0], off[1], off[2], off[3], off[4], off[5], off[6], off[7], off[8], off[9])
    for s in range(2):
        sy = 1.0 if s == 0 else -1.0
        j = idx[s]
        # arm: shoulder pitch, roll; elbow yaw, roll; wrist yaw; the fist sphere on the wrist
        r = _mul(_rot(1, q[j[0]]), _rot(2, q[j[1]]))
        p = np.array([0.0, sy * sy_off, sz_off])
        _move(p, r, upper, sy * elbow_y, 0.0)
        r = _mul(_mul(r, _rot(0, q[j[2]])), _rot(2, q[j[3]]))
        _move(p, r, lower, 0.0, 0.0)
        r = _mul(r, _rot(0, q[j[4]]))
        _move(p, r, hand_x, 0.0, -hand_z)
        o = out[s]
        o[:3, :3], o[:3, 3] = r, p
        o[3, :3], o[3, 3] = 0.0, 1.0
        # leg: the 45° hip yaw-pitch axis, hip roll, hip pitch; the knee pad on the knee joint
        tilt = _rot(0, -sy * math.pi / 4)
        r = _mul(_mul(tilt, _rot(1, q[j[5]])), tilt.T.copy())
        r = _mul(_mul(r, _rot(0, q[j[6]])), _rot(1, q[j[7]]))
        p = np.array([0.0, sy * hip_y, -hip_z])
        _move(p, r, 0.0, 0.0, -thigh)
        r = _mul(r, _rot(1, q[j[8]]))
        o = out[2 + s]
        o[:3, :3], o[:3, 3] = r, p
        o[3, :3], o[3, 3] = 0.0, 1.0


def contact_points(q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """contact_frames_reference, compiled: into out (4, 4, 4) when given (no allocation of
    the result per tick)."""
    out = np.empty((4, 4, 4)) if out is None else out
    _frames(np.asarray(q, dtype=float), _IDX, _OFF, out)
    return out
