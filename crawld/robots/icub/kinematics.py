"""Forward kinematics of the prepared iCub model, read from its URDF: each joint frame is its
parent's @ the joint's origin @ a rotation about its axis. Torso frame = the prepared base
(the waist, root_link turned to x forward, y left, z up). Pure numpy once the tree is read."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from functools import lru_cache

import numpy as np

from crawld.robots.icub import prepare
from crawld.robots.spawn import on_hands_and_knees


def axis_rotation(axis: np.ndarray, a: float) -> np.ndarray:
    """Rodrigues: rotation by a about the unit axis."""
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * (k @ k)


@lru_cache(maxsize=1)
def tree() -> tuple:
    """((joint, parent link, child link, origin 4×4, axis) in parent-first order, the sphere
    collisions {link: [(centre in link frame, radius)]})."""
    robot = ET.parse(prepare.prepared()).getroot()
    joints = []
    for j in robot.findall("joint"):
        ax = np.array(list(map(float, j.find("axis").get("xyz").split())))
        joints.append((j.get("name"), j.find("parent").get("link"), j.find("child").get("link"),
                       prepare.origin(j), ax / np.linalg.norm(ax)))
    order, known = [], {"root_link"}
    while len(order) < len(joints):  # parents before children
        for j in joints:
            if j not in order and j[1] in known:
                order.append(j)
                known.add(j[2])
    spheres = {}
    for link in robot.findall("link"):
        for c in link.findall("collision"):
            s = c.find("geometry/sphere")
            if s is not None:
                spheres.setdefault(link.get("name"), []).append(
                    (prepare.origin(c)[:3, 3], float(s.get("radius"))))
    return tuple(order), spheres


def link_frames(q: dict[str, float]) -> dict[str, np.ndarray]:
    """Torso-frame 4×4 pose of every link for joint angles {name: rad} (missing: 0)."""
    joints, _ = tree()
    f = {"root_link": np.eye(4)}
    for name, parent, child, o, ax in joints:
        r = np.eye(4)
        r[:3, :3] = axis_rotation(ax, q.get(name, 0.0))
        f[child] = f[parent] @ o @ r
    return f


def pads(q: dict[str, float]) -> dict[str, tuple[np.ndarray, float]]:
    """Torso-frame centre and radius of the spheres the crawl stands on: hands, knee pads."""
    f = link_frames(q)
    _, spheres = tree()
    return {f"{link}:{i}": ((f[link] @ np.append(c, 1.0))[:3], r)
            for link, ss in spheres.items() for i, (c, r) in enumerate(ss)}


def spawn_pose_named(q: dict[str, float]) -> tuple[float, float]:
    """(height, pitch) of the torso frame that puts hands and knee pads just on the plane,
    pitched so that both pairs touch together."""
    p = pads(q)
    hands = [v for k, v in p.items() if "hand" in k]
    knees = [v for k, v in p.items() if "lower_leg" in k]

    return on_hands_and_knees(hands, knees)
