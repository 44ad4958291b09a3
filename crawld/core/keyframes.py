"""Playing keyframes (lying down, getting up): each keyframe's share of the sequence's time,
and the joint targets t s in, eased (smoothstep) from one keyframe to the next. Pure."""

from __future__ import annotations

import numpy as np

# (what it does, whole-body posture or None = hold where the sequence began, weight)
Keyframe = tuple[str, "np.ndarray | None", float]


def timed(frames: tuple[Keyframe, ...], total_s: float) -> list[tuple[np.ndarray | None, float]]:
    """(posture, seconds) of each keyframe, the weights scaled to total_s."""
    w = sum(f[2] for f in frames)
    return [(None if f[1] is None else f[1].copy(), total_s * f[2] / w) for f in frames]


def smooth(u: float) -> float:
    u = min(1.0, max(0.0, u))
    return u * u * (3 - 2 * u)


def along(q0: np.ndarray, frames, t: float) -> np.ndarray:
    """Joint targets t s into keyframes [(posture, seconds)] played from q0, easing (smoothstep)
    from each to the next; a posture None holds the joints where the previous one left them."""
    prev = q0
    for q, d in frames:
        q = prev if q is None else q
        if t < d:
            return prev + smooth(t / d) * (q - prev)
        t -= d
        prev = q
    return prev


def entry_plan(mode: str, imu_angle, rest, getup, safety_cfg, daemon_cfg):
    """(kind, [(posture, seconds)]) one entry into `mode` plays, chosen from the IMU angles as
    they are then (None: no sample yet). resting: "lower" (rest from hands and knees), "prone"
    (already lying on the belly: rest's last keyframe only), "fallen" (on a side or its back:
    no motion, relax where it lies). posture: "getup" (lying prone) or ("", None): interpolate
    to the crawl posture."""
    from crawld.core import safety

    lying = imu_angle is not None and safety.prone(imu_angle, safety_cfg)
    if mode == "resting":
        frames = timed(rest, daemon_cfg.rest_s)
        if imu_angle is not None and safety.fallen(imu_angle, safety_cfg, lying=True):
            return "fallen", []
        return ("prone", frames[-1:]) if lying else ("lower", frames)
    if mode == "posture" and lying:
        return "getup", timed(getup, daemon_cfg.getup_s)
    return "", None
