"""Where a crawling robot starts: its torso frame just above the floor on its hands and knees."""

from __future__ import annotations

import math

from crawld.core.rotations import rot_y

CLEARANCE_M = 0.002  # the spheres start this far above the plane (no initial penetration)


def on_hands_and_knees(hands, knees, lo: float = -math.pi / 2,
                       hi: float = math.pi / 2) -> tuple[float, float]:
    """(height, pitch) of the torso frame that puts two sets of contact spheres, each
    (centre in the torso frame, radius), just on the plane, the torso pitched so that both sets
    touch together: the pitch bisected in [lo, hi], where the hands are above the knees at lo
    and below them at hi."""
    def heights(pitch: float) -> tuple[float, float]:
        r = rot_y(pitch)
        return (min((r @ c)[2] - rad for c, rad in hands),
                min((r @ c)[2] - rad for c, rad in knees))

    for _ in range(60):
        mid = 0.5 * (lo + hi)
        hz, kz = heights(mid)
        lo, hi = (mid, hi) if hz > kz else (lo, mid)
    pitch = 0.5 * (lo + hi)
    return -min(heights(pitch)) + CLEARANCE_M, pitch
