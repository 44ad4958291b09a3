"""The iCub's joint table, read from the icub-models URDF (iCubGazeboV2_5): names, limits,
velocities and efforts of its 32 revolute joints, in YARP's part order (torso, head, left arm,
right arm, left leg, right leg; each part's joints in its control board's axis order), so a
body-order vector is the six control boards' vectors one after the other.

The URDF's limits are the real robot's. Its efforts and velocities are too for the legs (hip
pitch 55.5 N·m, 5.1 rad/s; the rest 37 N·m, 7.64 rad/s), but for the torso, head and arms it
writes 50000, Gazebo's "unlimited": those are replaced by EFFORT_DEFAULT / VELOCITY_DEFAULT,
the iCub's own figures where they are published (docs/icub.md, "Joint table").
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import lru_cache

import numpy as np

from crawld.robots.icub import prepare

PARTS: dict[str, tuple[str, ...]] = {
    "torso": ("torso_yaw", "torso_roll", "torso_pitch"),
    "head": ("neck_pitch", "neck_roll", "neck_yaw"),
    **{f"{side}_arm": tuple(f"{s}_{j}" for j in (
        "shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_prosup",
        "wrist_pitch", "wrist_yaw")) for side, s in (("left", "l"), ("right", "r"))},
    **{f"{side}_leg": tuple(f"{s}_{j}" for j in (
        "hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll"))
       for side, s in (("left", "l"), ("right", "r"))},
}
NAMES: tuple[str, ...] = tuple(n for part in PARTS.values() for n in part)

PLACEHOLDER = 1000.0  # an effort or velocity above this is Gazebo's "unlimited"
# (effort N·m, velocity rad/s) where the URDF has the placeholder, by joint (side dropped)
EFFORT_DEFAULT = {"torso_yaw": 36.0, "torso_roll": 36.0, "torso_pitch": 36.0,
                  "neck_pitch": 10.0, "neck_roll": 10.0, "neck_yaw": 10.0,
                  "shoulder_pitch": 36.0, "shoulder_roll": 36.0, "shoulder_yaw": 20.0,
                  "elbow": 20.0, "wrist_prosup": 3.0, "wrist_pitch": 3.0, "wrist_yaw": 3.0}
VELOCITY_DEFAULT = 5.0  # rad/s (≈ 290 °/s: the arms' and torso's harmonic drives)

# The joints each role of crawld.core.extended.ROLES is played by, (left, right)
ROLE_JOINTS: dict[str, tuple[str, str]] = {
    "ShoulderPitch": ("l_shoulder_pitch", "r_shoulder_pitch"),
    "HipPitch": ("l_hip_pitch", "r_hip_pitch"),
    "ElbowRoll": ("l_elbow", "r_elbow"),
    "ShoulderRoll": ("l_shoulder_roll", "r_shoulder_roll"),
    "HipRoll": ("l_hip_roll", "r_hip_roll"),
    "KneePitch": ("l_knee", "r_knee"),
}
# The sign of each role's joint against NAO's convention (crawld.core.extended's map is
# written in it), (left, right): on the iCub a higher hip pitch moves the knee forward (NAO:
# lower), the knee folds negative (NAO: positive), elbow, shoulder roll and hip roll are the
# same sense on both sides (+ flexes / abducts; NAO mirrors the right side).
ROLE_SIGN: dict[str, tuple[float, float]] = {
    "ShoulderPitch": (1.0, 1.0), "HipPitch": (-1.0, -1.0), "ElbowRoll": (-1.0, 1.0),
    "ShoulderRoll": (1.0, -1.0), "HipRoll": (1.0, -1.0), "KneePitch": (-1.0, -1.0)}
MAIN_JOINT = {"LArm": "l_shoulder_pitch", "RArm": "r_shoulder_pitch", "LLeg": "l_hip_pitch",
              "RLeg": "r_hip_pitch"}


@lru_cache(maxsize=1)
def table() -> dict[str, tuple[float, float, float, float]]:
    """{joint: (lower, upper, velocity, effort)} of the revolute joints of the URDF, with the
    placeholders replaced."""
    out = {}
    for j in ET.parse(prepare.source_urdf()).getroot().iter("joint"):
        if j.get("type") != "revolute":
            continue
        lim, name = j.find("limit"), j.get("name")
        lo, hi, vel, eff = (float(lim.get(k)) for k in ("lower", "upper", "velocity", "effort"))
        base = name[2:] if name[:2] in ("l_", "r_") else name
        if eff > PLACEHOLDER:
            eff = EFFORT_DEFAULT[base]
        if vel > PLACEHOLDER:
            vel = VELOCITY_DEFAULT
        out[name] = (lo, hi, vel, eff)
    return out


def arrays() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, velocity, effort) in body order (NAMES)."""
    t = table()
    missing = set(NAMES) - set(t)
    if missing:
        raise ValueError(f"icub: the URDF has no joint {', '.join(sorted(missing))}")
    a = np.array([t[n] for n in NAMES])
    return a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy(), a[:, 3].copy()


def count_by_part() -> dict[str, int]:
    """Degrees of freedom per kind of part, as the paper's Table I counts them (Head, Arm
    (one), Torso, Leg (one)): the revolute joints of the URDF, fingers and eyes excluded
    (this model has neither)."""
    return {"Head": len(PARTS["head"]), "Arm": len(PARTS["left_arm"]),
            "Torso": len(PARTS["torso"]), "Leg": len(PARTS["left_leg"])}
