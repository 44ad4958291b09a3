"""Named whole-body postures (rad, Body order). The crawl posture is what the CPG oscillates
around (§III-A: weight on the legs, legs opened so the feet clear the ground)."""

from __future__ import annotations

import numpy as np

from crawld import robot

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
    return robot.clip_to_limits(robot.vector(values))


def crawl() -> np.ndarray:
    return mirrored(CRAWL_LEFT, HEAD)
