"""Named whole-body postures (rad, Body order). The crawl posture is what the CPG oscillates
around (§III-A: weight on the legs, legs opened so the feet clear the ground)."""

from __future__ import annotations

import numpy as np

from crawld import robots
from crawld.robots.nao import joints as robot

# Left side; the right side is mirrored through robot.MIRROR.
CRAWL_LEFT = {
    "ShoulderPitch": 0.354,  # arms forward of vertical (tuned, crawl-findings had 0.175)
    "ShoulderRoll": 0.0,
    "ElbowYaw": 0.0,
    "ElbowRoll": -0.035,  # straight arm (limit −0.0349)
    "WristYaw": 0.0,
    "HipYawPitch": 0.0,
    "HipRoll": 0.251,  # legs opened outward so the feet do not drag (§III-A)
    "HipPitch": -0.845,
    "KneePitch": 1.833,  # shin ~25° above horizontal: toes clear, knee pads on the ground
    "AnklePitch": 0.90,
    "AnkleRoll": 0.0,
}
HEAD = {"HeadYaw": 0.0, "HeadPitch": -0.5}


def mirrored(left: dict[str, float], head: dict[str, float] | None = None) -> np.ndarray:
    """Body-order vector from left-side values, right side mirrored, clipped to limits."""
    values = dict(head or {})
    for name, v in left.items():
        values["L" + name] = v
        values["R" + name] = v * robot.MIRROR[robot.INDEX["R" + name]]
    return robot.clip_to_limits(robots.vector(robot.NAMES, values))


def crawl() -> np.ndarray:
    return mirrored(CRAWL_LEFT, HEAD)


# --- Rest (lying down) and getting up: keyframes as data -----------------------------------
# A keyframe is (what it does, left-side joint values that differ from the crawl posture,
# weight). The weights share the sequence's duration (daemon.rest_s, daemon.getup_s) and the
# controller eases (smoothstep) from one keyframe to the next; posture None holds the joints
# where they were when the sequence began. Values come from the PyBullet NAO (docs/gait.md,
# "Rest: lying down and getting up"), where every one is reached within the joint's effort.
Keyframe = tuple[str, dict[str, float] | None, float]

# The arms bend elbows-out while the hips flex, so the chest comes down over hands and knees
# that stay where they are (the weight moves onto the hands); then the hips extend and the arms
# fold back: the body slides forward onto the belly, which lands first, and the chest follows.
ELBOWS_OUT = {"ShoulderPitch": 0.6, "ShoulderRoll": 0.79, "ElbowRoll": -1.5, "HipPitch": -0.26}
PRONE_LEFT = {"ShoulderPitch": 1.25, "ShoulderRoll": 0.49, "ElbowRoll": -1.54,
              "HipPitch": 0.48, "KneePitch": 1.5}
REST: tuple[Keyframe, ...] = (
    ("hands and knees", {}, 1.0),
    ("elbows out, chest down", ELBOWS_OUT, 2.5),
    ("onto the belly", PRONE_LEFT, 3.0),
    ("settle", PRONE_LEFT, 1.0),  # the belly lands and the chest follows, still stiff
)
GETUP: tuple[Keyframe, ...] = (
    ("stiffen where it lies", None, 0.5),
    ("knees under, arms back", {"ShoulderPitch": 1.49, "ShoulderRoll": 0.85, "ElbowYaw": -0.6,
                                "ElbowRoll": -0.87, "HipYawPitch": -1.0, "HipRoll": -0.379,
                                "HipPitch": -1.28, "KneePitch": 2.11, "AnklePitch": 0.92}, 2.0),
    ("arms forward, folded", {"ShoulderPitch": 0.54, "ShoulderRoll": 0.79, "ElbowYaw": 1.33,
                              "ElbowRoll": -1.29, "HipYawPitch": -1.145, "HipRoll": -0.03,
                              "HipPitch": -1.32, "KneePitch": 2.11, "AnklePitch": 0.92}, 2.0),
    # out to the side before they swing forward: swept forward from beside the belly the hand
    # drags on the floor and can stick there (a third of the get-ups ended at 78° pitch)
    ("arms out to the sides", {"ShoulderPitch": 0.9, "ShoulderRoll": 1.3265, "ElbowYaw": 1.33,
                               "ElbowRoll": -0.3, "HipYawPitch": -1.145, "HipRoll": -0.03,
                               "HipPitch": -1.32, "KneePitch": 2.11, "AnklePitch": 0.92}, 1.0),
    ("hands out and forward", {"ShoulderPitch": -1.42, "ShoulderRoll": 1.3265, "ElbowYaw": 0.33,
                               "ElbowRoll": -0.1, "HipYawPitch": -0.49, "HipRoll": 0.29,
                               "HipPitch": -1.34, "KneePitch": 2.11, "AnklePitch": 0.8}, 2.0),
    ("chest up", {"ShoulderPitch": -0.08, "ShoulderRoll": -0.03, "ElbowYaw": -0.17,
                  "ElbowRoll": -1.29, "HipYawPitch": -0.66, "HipRoll": 0.79, "HipPitch": -0.76,
                  "KneePitch": 1.84, "AnklePitch": 0.53}, 2.0),
    ("hands and knees", {}, 3.0),
)


def _pose(left: dict[str, float] | None) -> np.ndarray | None:
    if left is None:
        return None
    head = {k: v for k, v in left.items() if k.startswith("Head")}
    body = {k: v for k, v in left.items() if not k.startswith("Head")}
    return mirrored({**CRAWL_LEFT, **body}, {**HEAD, **head})


def resolved(frames: tuple[Keyframe, ...]) -> tuple:
    """The keyframes with whole-body postures (crawld.robots.Keyframe)."""
    return tuple((label, _pose(left), w) for label, left, w in frames)
