"""Closed-form forward kinematics of the NAO H25 V5 from its published link offsets.

Frames follow NAO's convention: torso frame x forward, y left, z up; at q = 0 the robot stands
with the arms pointing forward. Every joint frame sits at its joint and turns with it (it is
the frame of the link the joint moves, as in the published URDF). Pure numpy, no I/O.
"""

from __future__ import annotations

import math

import numpy as np

from crawld.core.rotations import rot_x, rot_y, rot_z
from crawld.robots.nao.joints import INDEX
from crawld.robots.spawn import on_hands_and_knees

# Published link offsets, m (NAO H25 documentation, "links").
NeckOffsetZ = 0.1265
ShoulderOffsetY = 0.098
ShoulderOffsetZ = 0.100
UpperArmLength = 0.105
ElbowOffsetY = 0.015
LowerArmLength = 0.05595
HandOffsetX = 0.05775
HandOffsetZ = 0.01231
HipOffsetY = 0.050
HipOffsetZ = 0.085
ThighLength = 0.100
TibiaLength = 0.1029
SoleHeight = 0.04511  # ankle → sole in the V5 URDF (the documentation's FootHeight is 45.19 mm)

# Named points of the skeleton: point → the joint whose frame it is.
POINTS: dict[str, str] = {
    "Head": "HeadPitch",
    "LShoulder": "LShoulderRoll",
    "LElbow": "LElbowRoll",
    "LWrist": "LWristYaw",
    "LHip": "LHipPitch",
    "LKnee": "LKneePitch",
    "LAnkle": "LAnkleRoll",
    "RShoulder": "RShoulderRoll",
    "RElbow": "RElbowRoll",
    "RWrist": "RWristYaw",
    "RHip": "RHipPitch",
    "RKnee": "RKneePitch",
    "RAnkle": "RAnkleRoll",
}

# Segments to draw a stick figure (telemetry): pairs of point names ("Neck"/"Pelvis" = torso).
BONES: tuple[tuple[str, str], ...] = (
    ("Neck", "Head"), ("Neck", "Pelvis"),
    ("Neck", "LShoulder"), ("LShoulder", "LElbow"), ("LElbow", "LWrist"), ("LWrist", "LHand"),
    ("Neck", "RShoulder"), ("RShoulder", "RElbow"), ("RElbow", "RWrist"), ("RWrist", "RHand"),
    ("Pelvis", "LHip"), ("LHip", "LKnee"), ("LKnee", "LAnkle"), ("LAnkle", "LSole"),
    ("Pelvis", "RHip"), ("RHip", "RKnee"), ("RKnee", "RAnkle"), ("RAnkle", "RSole"),
)


def _t(p=(0.0, 0.0, 0.0), r: np.ndarray | None = None) -> np.ndarray:
    m = np.eye(4)
    if r is not None:
        m[:3, :3] = r
    m[:3, 3] = p
    return m


def _hip_yaw_pitch(a: float, sign: int) -> np.ndarray:
    """Rotation about NAO's 45° hip axis (0, 1/√2, −sign/√2): left sign +1, right −1."""
    tilt = rot_x(-sign * np.pi / 4)  # maps y onto the hip axis
    return tilt @ rot_y(a) @ tilt.T


def joint_frames(q: np.ndarray) -> dict[str, np.ndarray]:
    """Torso-frame 4×4 pose of every joint frame (hands excluded: they carry no link)."""
    q = np.asarray(q, dtype=float)

    def a(name: str) -> float:
        return float(q[INDEX[name]])

    f: dict[str, np.ndarray] = {}
    f["HeadYaw"] = _t((0, 0, NeckOffsetZ), rot_z(a("HeadYaw")))
    f["HeadPitch"] = f["HeadYaw"] @ _t(r=rot_y(a("HeadPitch")))
    for s, sy in (("L", 1.0), ("R", -1.0)):
        sp = _t((0, sy * ShoulderOffsetY, ShoulderOffsetZ), rot_y(a(s + "ShoulderPitch")))
        f[s + "ShoulderPitch"] = sp
        f[s + "ShoulderRoll"] = sp @ _t(r=rot_z(a(s + "ShoulderRoll")))
        f[s + "ElbowYaw"] = f[s + "ShoulderRoll"] @ _t(
            (UpperArmLength, sy * ElbowOffsetY, 0), rot_x(a(s + "ElbowYaw")))
        f[s + "ElbowRoll"] = f[s + "ElbowYaw"] @ _t(r=rot_z(a(s + "ElbowRoll")))
        f[s + "WristYaw"] = f[s + "ElbowRoll"] @ _t((LowerArmLength, 0, 0), rot_x(a(s + "WristYaw")))

        hyp = _t((0, sy * HipOffsetY, -HipOffsetZ), _hip_yaw_pitch(a(s + "HipYawPitch"), int(sy)))
        f[s + "HipYawPitch"] = hyp
        f[s + "HipRoll"] = hyp @ _t(r=rot_x(a(s + "HipRoll")))
        f[s + "HipPitch"] = f[s + "HipRoll"] @ _t(r=rot_y(a(s + "HipPitch")))
        f[s + "KneePitch"] = f[s + "HipPitch"] @ _t((0, 0, -ThighLength), rot_y(a(s + "KneePitch")))
        f[s + "AnklePitch"] = f[s + "KneePitch"] @ _t((0, 0, -TibiaLength), rot_y(a(s + "AnklePitch")))
        f[s + "AnkleRoll"] = f[s + "AnklePitch"] @ _t(r=rot_x(a(s + "AnkleRoll")))
    return f


def points(q: np.ndarray) -> dict[str, np.ndarray]:
    """Torso-frame positions of the skeleton points (POINTS plus hand tips, soles, neck, pelvis)."""
    f = joint_frames(q)
    out = {name: f[joint][:3, 3].copy() for name, joint in POINTS.items()}
    for s in "LR":
        out[s + "Hand"] = (f[s + "WristYaw"] @ np.array([HandOffsetX, 0, -HandOffsetZ, 1.0]))[:3]
        out[s + "Sole"] = (f[s + "AnkleRoll"] @ np.array([0, 0, -SoleHeight, 1.0]))[:3]
    out["Neck"] = np.array([0, 0, ShoulderOffsetZ])
    out["Pelvis"] = np.array([0, 0, -HipOffsetZ])
    return out


def spawn_pose(q0: np.ndarray) -> tuple[float, float]:
    """(height, pitch) of the torso frame that puts fists and knee pads just on the plane, the
    torso pitched so that both pairs touch together."""
    f = joint_frames(q0)
    knee = [f[s + "KneePitch"][:3, 3] for s in "LR"]  # knee-pad sphere centres, r 0.03
    fist = [(f[s + "WristYaw"] @ np.array([HandOffsetX, 0, -HandOffsetZ, 1]))[:3]
            for s in "LR"]
    # fists above the knees when upright, below when prone
    return on_hands_and_knees([(x, 0.022) for x in fist], [(x, 0.03) for x in knee],
                              0.0, math.pi / 2)
