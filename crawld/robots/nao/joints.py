"""NAO H25 V5 robot description: the one source of truth for joint names, order and limits.

Order is NAOqi's ``ALMotion.getBodyNames("Body")`` for an H25 (26 joints). Units: rad, rad/s,
N·m. Figures from the published NAO documentation (see docs/ and the H25 reference table).
Everything outside crawld/robots/nao/ sees it as crawld.robots.get("nao") (this folder's ROBOT).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import numpy as np


@dataclass(frozen=True)
class Joint:
    name: str
    lower: float
    upper: float
    velocity: float  # max |q̇|, rad/s
    effort: float  # max torque, N·m
    mirror: int  # sign relating this joint to its left counterpart (roll/yaw flip)


def _j(name, lo, hi, vel, eff, mirror=1):
    return Joint(name, lo, hi, vel, eff, mirror)


JOINTS: tuple[Joint, ...] = (
    _j("HeadYaw", -2.0857, 2.0857, 8.268, 1.547),
    _j("HeadPitch", -0.6720, 0.5149, 7.194, 1.532),
    _j("LShoulderPitch", -2.0857, 2.0857, 8.268, 1.329),
    _j("LShoulderRoll", -0.3142, 1.3265, 7.194, 1.7835),
    _j("LElbowYaw", -2.0857, 2.0857, 8.268, 1.547),
    _j("LElbowRoll", -1.5446, -0.0349, 7.194, 1.532),
    _j("LWristYaw", -1.8238, 1.8238, 24.62, 0.4075),
    _j("LHand", 0.0, 1.0, 8.33, 0.292),
    _j("LHipYawPitch", -1.145303, 0.740810, 4.162, 3.348),
    _j("LHipRoll", -0.379472, 0.790477, 4.162, 3.348),
    _j("LHipPitch", -1.535889, 0.484090, 6.402, 3.023),
    _j("LKneePitch", -0.092346, 2.112528, 6.402, 3.023),
    _j("LAnklePitch", -1.189516, 0.922747, 6.402, 3.023),
    _j("LAnkleRoll", -0.397880, 0.769001, 4.162, 3.348),
    _j("RHipYawPitch", -1.145303, 0.740810, 4.162, 3.348),
    _j("RHipRoll", -0.790477, 0.379472, 4.162, 3.348, -1),
    _j("RHipPitch", -1.535889, 0.484090, 6.402, 3.023),
    _j("RKneePitch", -0.103083, 2.120198, 6.402, 3.023),
    _j("RAnklePitch", -1.186448, 0.932056, 6.402, 3.023),
    _j("RAnkleRoll", -0.769001, 0.397880, 4.162, 3.348, -1),
    _j("RShoulderPitch", -2.0857, 2.0857, 8.268, 1.329),
    _j("RShoulderRoll", -1.3265, 0.3142, 7.194, 1.7835, -1),
    _j("RElbowYaw", -2.0857, 2.0857, 8.268, 1.547, -1),
    _j("RElbowRoll", 0.0349, 1.5446, 7.194, 1.532, -1),
    _j("RWristYaw", -1.8238, 1.8238, 24.62, 0.4075, -1),
    _j("RHand", 0.0, 1.0, 8.33, 0.292),
)

NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS)
N_JOINTS = len(JOINTS)
INDEX: dict[str, int] = {n: i for i, n in enumerate(NAMES)}
LOWER = np.array([j.lower for j in JOINTS])
UPPER = np.array([j.upper for j in JOINTS])
VELOCITY = np.array([j.velocity for j in JOINTS])
EFFORT = np.array([j.effort for j in JOINTS])
MIRROR = np.array([j.mirror for j in JOINTS], dtype=float)

TOTAL_MASS_KG = 5.305  # published H25 V5 total

# The pitch joint each CPG cell drives (crawld.core.gaits.LIMBS order).
MAIN_JOINT: dict[str, str] = {
    "LArm": "LShoulderPitch",
    "RArm": "RShoulderPitch",
    "LLeg": "LHipPitch",
    "RLeg": "RHipPitch",
}


def clip_to_limits(q: np.ndarray) -> np.ndarray:
    """Joint vector clipped into NAO's published range."""
    return np.minimum(np.maximum(q, LOWER), UPPER)




def urdf_path() -> str:
    """Filesystem path of the NAO H25 V5 URDF shipped with crawld."""
    return str(resources.files("crawld.robots.nao") / "description" / "nao.urdf")
