"""Table I of the paper (mechanical configuration): a robot's degrees of freedom by part, counted
from the revolute and continuous joints of its URDF.

The counting rule (docs/compare.md), one joint name at a time, case-insensitive:
- Head: the neck (neck_*, Head*); the eyes (eye*) do not count.
- Arm: shoulder, elbow and wrist joints of one arm; hands and fingers (hand, finger, thumb,
  index, middle, ring, little, pinky) do not count.
- Torso: torso_*/waist joints (the NAO has none).
- Leg: hip, knee and ankle joints of one leg.
Arm and Leg are per limb, as in the paper: the left limb's joints (L…, l_…), checked against the
right's. NAO's HipYawPitch is one motor that moves both hips, but its URDF (like NAOqi) has a
joint in each leg (LHipYawPitch, RHipYawPitch): it counts once in each leg, so Leg = 6 as in the
paper (the whole NAO body has 25 motors, not 26). Anything else is listed as not counted.
Pure functions, plus the URDF read.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

PARTS = ("Head", "Arm", "Torso", "Leg")
# Table I of the paper, per robot: what the counts must come to
PAPER = {"icub": {"Head": 3, "Arm": 7, "Torso": 3, "Leg": 6},
         "nao": {"Head": 2, "Arm": 5, "Torso": 0, "Leg": 6}}

_EXCLUDED = re.compile(r"eye|hand|finger|thumb|index|middle|ring|little|pinky", re.I)
_PART = (("Head", re.compile(r"neck|head", re.I)),
         ("Arm", re.compile(r"shoulder|elbow|wrist", re.I)),
         ("Torso", re.compile(r"torso|waist|chest", re.I)),
         ("Leg", re.compile(r"hip|knee|ankle", re.I)))
LIMBS = ("Arm", "Leg")


def side(name: str) -> str | None:
    """"L", "R" or None (a joint on the body's midline) from NAO (LShoulderPitch) or iCub
    (l_shoulder_pitch) naming."""
    m = re.match(r"([LR])(?=[A-Z])|([lr])_", name)
    if not m:
        return None
    return (m.group(1) or m.group(2)).upper()


def part(name: str) -> str | None:
    """The Table I part a joint counts in, None if it does not count (eyes, fingers, other)."""
    if _EXCLUDED.search(name):
        return None
    for p, pattern in _PART:
        if pattern.search(name):
            return p
    return None


def table(joints: list[str]) -> dict:
    """{"counts": {part: n}, "joints": {part: [names]}, "not_counted": [names]} for the given
    actuated joint names. Arm and Leg count the left limb; a right limb with another count is
    an error (the table would have to say which)."""
    by: dict[str, list[str]] = {p: [] for p in PARTS}
    right: dict[str, list[str]] = {p: [] for p in LIMBS}
    skipped = []
    for j in joints:
        p = part(j)
        if p is None:
            skipped.append(j)
        elif p in LIMBS:
            s = side(j)
            if s is None:
                raise ValueError(f"joint {j!r}: an {p.lower()} joint without a side (L/R)")
            (by[p] if s == "L" else right[p]).append(j)
        else:
            by[p].append(j)
    for p in LIMBS:
        if len(right[p]) != len(by[p]):
            raise ValueError(f"{p}: left has {len(by[p])} joints, right {len(right[p])}")
    return {"counts": {p: len(v) for p, v in by.items()}, "joints": by, "not_counted": skipped}


def urdf_joints(path: str | Path) -> list[str]:
    """Names of the revolute and continuous joints of a URDF, in file order (fixed, prismatic
    and floating joints are no rotational degrees of freedom)."""
    root = ET.parse(path).getroot()
    return [j.get("name") for j in root.iter("joint") if j.get("type") in ("revolute", "continuous")]


def urdf_table(path: str | Path) -> dict:
    return table(urdf_joints(path))


def markdown(tables: dict[str, dict]) -> str:
    """Table I as markdown: rows Head, Arm, Torso, Leg; one column per robot, "joints / count"."""
    names = list(tables)
    lines = ["| part | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for p in PARTS:
        cells = []
        for n in names:
            js, c = tables[n]["joints"][p], tables[n]["counts"][p]
            cells.append(f"{', '.join(js)} / {c}" if js else f"– / {c}")
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
