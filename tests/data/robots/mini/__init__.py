"""A small second robot for the tests: 13 joints (no wrists, hands, ankles or hip yaw), the
legs first, limits of its own, its joint table read from its URDF. It exists to show the seam:
the controller drives it through the same CPG → map → limits path as the NAO, and nothing
outside this folder names it (crawld.robots.load)."""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from crawld import robots

URDF = Path(__file__).with_name("mini.urdf")


def _table() -> list[tuple[str, float, float, float, float]]:
    """(name, lower, upper, velocity, effort) of each moving joint, in the URDF's order."""
    out = []
    for j in ET.parse(URDF).getroot().iter("joint"):
        if j.get("type") == "revolute":
            lim = j.find("limit")
            out.append((j.get("name"), *(float(lim.get(k)) for k in
                                          ("lower", "upper", "velocity", "effort"))))
    return out


_T = _table()
NAMES = tuple(t[0] for t in _T)


# hands and knees: the same roles as the NAO's, its own angles (right rolls mirrored)
CRAWL = robots.vector(NAMES, {"LShoulderPitch": 0.3, "RShoulderPitch": 0.3, "LElbowRoll": -0.05,
                 "RElbowRoll": 0.05, "LHipRoll": 0.2, "RHipRoll": -0.2, "LHipPitch": -0.8,
                 "RHipPitch": -0.8, "LKneePitch": 1.7, "RKneePitch": 1.7, "HeadPitch": -0.4})
PRONE = robots.vector(NAMES, {"LShoulderPitch": 1.2, "RShoulderPitch": 1.2, "LHipPitch": 0.3,
                 "RHipPitch": 0.3, "LKneePitch": 0.2, "RKneePitch": 0.2})

ROBOT = robots.Robot(
    name="mini",
    names=NAMES,
    lower=np.array([t[1] for t in _T]),
    upper=np.array([t[2] for t in _T]),
    velocity=np.array([t[3] for t in _T]),
    effort=np.array([t[4] for t in _T]),
    mirror=np.array([-1.0 if n[0] == "R" and "Roll" in n else 1.0 for n in NAMES]),
    main_joint={"LArm": "LShoulderPitch", "RArm": "RShoulderPitch", "LLeg": "LHipPitch",
                "RLeg": "RHipPitch"},
    map_index=robots.map_index(NAMES),
    crawl_posture=CRAWL,
    rest=(("down", PRONE, 1.0),),
    getup=(("stiffen", None, 0.2), ("hands and knees", CRAWL, 1.0)),
    urdf=str(URDF),
    mass_kg=1.4,
)
