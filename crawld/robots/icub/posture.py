"""The iCub's postures (rad, body order: crawld.robots.icub.joints.NAMES).

The crawl posture starts from Righetti and Degallier's iCub crawl as published in
serena-ivaldi/iCub_crawling (app configuration, YARP part order): arms (shoulder pitch, roll,
yaw, elbow) −1.2, 0.35, 0.26, 0.42; legs (hip pitch, roll, yaw, knee) 1.4, 0.4, 0, −2.0; torso
(yaw, roll, pitch) 0, 0, −0.15; neck pitch 0.4 (the URDF's limit is 0.384: clipped). Both
sides take the same values: the iCub's right joints turn the mirrored way by construction
(+ abducts and flexes on either side), unlike NAO's whose right rolls are negated.
CRAWL_TUNED holds what the tuning in simulation changed (docs/icub.md, "Tuning").
"""

from __future__ import annotations

import numpy as np

from crawld import robots
from crawld.robots.icub import joints

SIDE_VALUES = {  # per side, the joint name without l_/r_
    "shoulder_pitch": -1.2, "shoulder_roll": 0.35, "shoulder_yaw": 0.26, "elbow": 0.42,
    "hip_pitch": 1.4, "hip_roll": 0.4, "hip_yaw": 0.0, "knee": -2.0,
}
CENTRE = {"torso_yaw": 0.0, "torso_roll": 0.0, "torso_pitch": -0.15, "neck_pitch": 0.4}
CRAWL_TUNED: dict[str, float] = {"shoulder_pitch": -0.8, "hip_pitch": 1.2}


def whole(side: dict[str, float], centre: dict[str, float]) -> np.ndarray:
    """Body-order vector: side values on both sides, clipped into the joint range."""
    values = dict(centre)
    for k, v in side.items():
        values["l_" + k] = values["r_" + k] = v
    lo, hi, _, _ = joints.arrays()
    return np.clip(robots.vector(joints.NAMES, values), lo, hi)


def crawl() -> np.ndarray:
    return whole({**SIDE_VALUES, **CRAWL_TUNED}, CENTRE)


def named(q: np.ndarray) -> dict[str, float]:
    return dict(zip(joints.NAMES, map(float, q)))


# --- Rest: lying down from hands and knees, under control ------------------------------------
# (what it does, side values that differ from the crawl posture, weight). The hands slide
# forward as the hips open and the knees unfold: the waist comes down between the hands and
# the knees, the chest lands on the forearms and the belly last.
REST_FRAMES = (
    ("hands and knees", {}, 1.0),
    ("hands forward, hips down", {"shoulder_pitch": -1.55, "elbow": 0.9, "hip_pitch": 0.9,
                                  "knee": -1.6}, 2.5),
    ("onto the belly", {"shoulder_pitch": -1.6, "shoulder_roll": 0.5, "elbow": 1.4,
                        "hip_pitch": 0.2, "knee": -0.6}, 3.0),
    ("settle", {"shoulder_pitch": -1.6, "shoulder_roll": 0.5, "elbow": 1.4, "hip_pitch": 0.2,
                "knee": -0.6}, 1.0),
)


def rest() -> tuple:
    base = {**SIDE_VALUES, **CRAWL_TUNED}
    return tuple((label, whole({**base, **side}, CENTRE), w) for label, side, w in REST_FRAMES)


NO_GETUP = ("the iCub has no get-up sequence (getting up from prone is NAO-only in crawld): "
            "put it on hands and knees by hand, or reset the simulation")
