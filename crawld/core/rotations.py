"""Rotation matrices about the axes and the log map (axis × angle) of a rotation. Pure numpy."""

from __future__ import annotations

import numpy as np


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rotation_vector(r: np.ndarray) -> np.ndarray:
    """Axis × angle (rad) of the rotation matrix r (the log map), for angles below π."""
    return np.array(rotation_vector3(r))


def rotation_vector3(r: np.ndarray) -> tuple[float, float, float]:
    """rotation_vector as three floats, for a caller per control period: plain float arithmetic
    (the same operations, in the same order, as on arrays), numpy's arccos and sin kept (they
    need not round as the math module's do)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r.tolist()
    c = min(1.0, max(-1.0, (r00 + r11 + r22 - 1.0) / 2.0))
    angle = float(np.arccos(c))
    x, y, z = (r21 - r12) / 2.0, (r02 - r20) / 2.0, (r10 - r01) / 2.0
    s = float(np.sin(angle))
    if s > 1e-9:
        k = angle / s
        return x * k, y * k, z * k
    return x, y, z
