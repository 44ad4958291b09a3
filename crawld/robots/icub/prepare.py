"""The iCub's simulation model, prepared from the official icub-models URDF (iCubGazeboV2_5).

The published model is for Gazebo: 212 joints, 180 of them fixed frames (skin patches, IMUs,
force-torque sensors) without inertia, which PyBullet loads as 1 kg each, and 37 collision
meshes, slow to collide on a crawl (67 contacts lying down). What this writes, once, into the
user cache (prepared(): ~/.cache/crawld/icub/, $XDG_CACHE_HOME honoured), is the same robot as
33 links and its 32 revolute joints:
- every fixed joint is merged into its parent: the child's inertia joins the parent's (mass,
  centre of mass, inertia about the combined centre by the parallel-axis theorem), its visual
  and collision shapes and its child joints move into the parent's frame;
- the base, root_link (the waist, x backward and y to the robot's right in the URDF), is
  turned half a turn about z, so the base frame is crawld's torso frame: x forward, y left;
- the collision meshes are replaced with primitives fitted to them (fit_primitive): a box for
  the waist, chest, hips, head and feet, a capsule along each limb segment, a sphere on each
  hand and each knee (the pads the crawl stands on, as the NAO's knee pads), so contacts are
  few and smooth; the visual meshes stay (the 3D view draws them).
Masses are the URDF's, untouched: 33.06 kg. Pure numpy and xml.etree; the mesh files are read
from the installed icub-models package, nothing of the model is copied into crawld.
"""

from __future__ import annotations

import hashlib
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from crawld.core.rotations import rot_x, rot_y, rot_z

MODEL = "iCubGazeboV2_5"
VERSION = 1  # of this preparation: a change rewrites the cached file


def source_urdf() -> Path:
    """The icub-models URDF (a dependency of crawld: pip's icub-models)."""
    import icub_models

    return Path(icub_models.get_model_file(MODEL))


def _share(urdf: Path) -> Path:
    return urdf.parents[2]  # .../share/iCub/robots/<model>/model.urdf → .../share/iCub


# --- frames ------------------------------------------------------------------------------------

def rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw: R = Rz(y) Ry(p) Rx(r)."""
    return rot_z(y) @ rot_y(p) @ rot_x(r)


def matrix_rpy(m: np.ndarray) -> tuple[float, float, float]:
    """The inverse of rpy_matrix (pitch in [−π/2, π/2])."""
    p = math.asin(max(-1.0, min(1.0, -m[2, 0])))
    if abs(m[2, 0]) < 1 - 1e-12:
        return math.atan2(m[2, 1], m[2, 2]), p, math.atan2(m[1, 0], m[0, 0])
    return math.atan2(-m[1, 2], m[1, 1]), p, 0.0


def origin(el) -> np.ndarray:
    """4×4 pose of an element's <origin> (identity when absent)."""
    t = np.eye(4)
    o = el.find("origin") if el is not None else None
    if o is not None:
        t[:3, :3] = rpy_matrix(*map(float, o.get("rpy", "0 0 0").split()))
        t[:3, 3] = list(map(float, o.get("xyz", "0 0 0").split()))
    return t


def set_origin(el, t: np.ndarray) -> None:
    o = el.find("origin")
    if o is None:
        o = ET.Element("origin")
        el.insert(0, o)
    o.set("xyz", " ".join(f"{v:.9g}" for v in t[:3, 3]))
    o.set("rpy", " ".join(f"{v:.9g}" for v in matrix_rpy(t[:3, :3])))


# --- inertia -----------------------------------------------------------------------------------

def inertial(link) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, 3×3 inertia about it in the link frame) of a URDF link."""
    el = link.find("inertial")
    if el is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    t = origin(el)
    i = {k: float(v) for k, v in el.find("inertia").attrib.items()}
    inertia = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                        [i["ixz"], i["iyz"], i["izz"]]])
    r = t[:3, :3]
    return float(el.find("mass").get("value")), t[:3, 3].copy(), r @ inertia @ r.T


def combine(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre and inertia (about that centre) of rigidly joined parts, each (m, c, I)
    in one frame: the parallel-axis theorem."""
    m = sum(p[0] for p in parts)
    if m <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    c = sum(p[0] * p[1] for p in parts) / m
    inertia = np.zeros((3, 3))
    for mi, ci, ii in parts:
        d = ci - c
        inertia += ii + mi * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, inertia


def moved(part, t: np.ndarray):
    """A part (m, c, I) expressed in the frame that t maps it from."""
    m, c, inertia = part
    r = t[:3, :3]
    return m, r @ c + t[:3, 3], r @ inertia @ r.T


def _write_inertial(link, part) -> None:
    for el in link.findall("inertial"):
        link.remove(el)
    m, c, inertia = part
    el = ET.SubElement(link, "inertial")
    ET.SubElement(el, "origin", xyz=" ".join(f"{v:.9g}" for v in c), rpy="0 0 0")
    ET.SubElement(el, "mass", value=f"{m:.9g}")
    ET.SubElement(el, "inertia", **{k: f"{inertia[a, b]:.9g}" for k, (a, b) in (
        ("ixx", (0, 0)), ("ixy", (0, 1)), ("ixz", (0, 2)), ("iyy", (1, 1)), ("iyz", (1, 2)),
        ("izz", (2, 2)))})


# --- the merge ---------------------------------------------------------------------------------

def merge_fixed(robot: ET.Element, base_turn: np.ndarray | None = None) -> None:
    """Fold every fixed joint's child link into its parent, in place (see the module's
    docstring); base_turn: a 4×4 re-expressing the root link (new frame in the old)."""
    links = {el.get("name"): el for el in robot.findall("link")}
    joints = robot.findall("joint")
    parent_of = {j.find("child").get("link"): j for j in joints}
    if base_turn is not None:
        root = next(n for n in links if n not in parent_of)
        _transform_link(links[root], np.linalg.inv(base_turn), [
            j for j in joints if j.find("parent").get("link") == root])
    for j in [j for j in joints if j.get("type") == "fixed"]:
        parent, child = j.find("parent").get("link"), j.find("child").get("link")
        t = origin(j)
        c = links.pop(child)
        p = links[parent]
        _write_inertial(p, combine([inertial(p), moved(inertial(c), t)]))
        for kind in ("visual", "collision"):
            for el in c.findall(kind):
                set_origin(el, t @ origin(el))
                p.append(el)
        for k in joints:
            if k.find("parent").get("link") == child:
                k.find("parent").set("link", parent)
                set_origin(k, t @ origin(k))
        robot.remove(c)
        robot.remove(j)
    for el in list(robot):  # Gazebo plugins and sensor tags name the merged frames
        if el.tag not in ("link", "joint", "material"):
            robot.remove(el)


def _transform_link(link, t: np.ndarray, child_joints) -> None:
    """Re-express a link's contents and its child joints' origins by t (old frame → new)."""
    if link.find("inertial") is not None:
        _write_inertial(link, moved(inertial(link), t))
    for kind in ("visual", "collision"):
        for el in link.findall(kind):
            set_origin(el, t @ origin(el))
    for k in child_joints:
        set_origin(k, t @ origin(k))


# --- collision primitives ----------------------------------------------------------------------

def stl_vertices(path: Path) -> np.ndarray:
    """The vertices (n × 3) of a binary STL file."""
    data = path.read_bytes()
    n = int.from_bytes(data[80:84], "little")
    tri = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                              ("a", "<u2")]), count=n, offset=84)
    return tri["v"].reshape(-1, 3).astype(float)


def mesh_points(collision, share: Path) -> np.ndarray:
    """A collision mesh's vertices in its link's frame."""
    mesh = collision.find("geometry/mesh")
    path = share / mesh.get("filename").removeprefix("package://iCub/")
    v = stl_vertices(path) * np.array(list(map(float, mesh.get("scale", "1 1 1").split())))
    t = origin(collision)
    return v @ t[:3, :3].T + t[:3, 3]


def fit_primitive(points: np.ndarray, kind: str) -> tuple[np.ndarray, dict]:
    """(4×4 pose in the link frame, URDF geometry attributes) of a primitive about points:
    `box` the box along the points' principal axes, `capsule` a capsule along the longest of
    them (radius: the 90th percentile distance from the axis, so flanges do not inflate it),
    `sphere` about the centre, 1.5 × the smallest half-extent (a hand is flat: about a fist)."""
    c = points.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((points - c).T))
    r = vecs[:, ::-1]  # longest axis first
    if np.linalg.det(r) < 0:
        r[:, 2] = -r[:, 2]
    local = (points - c) @ r
    lo, hi = local.min(axis=0), local.max(axis=0)
    centre = c + r @ ((lo + hi) / 2)
    t = np.eye(4)
    t[:3, 3] = centre
    if kind == "box":
        t[:3, :3] = r
        return t, {"box": {"size": " ".join(f"{v:.5f}" for v in hi - lo)}}
    if kind == "capsule":
        t[:3, :3] = r[:, [1, 2, 0]]  # a URDF capsule lies along its z
        radial = np.linalg.norm(local[:, 1:] - ((lo + hi) / 2)[1:], axis=1)
        radius = float(np.percentile(radial, 90))
        return t, {"capsule": {"radius": f"{radius:.5f}",  # length: of the cylinder part
                               "length": f"{max(hi[0] - lo[0] - 2 * radius, 0.0):.5f}"}}
    radius = float(np.sort((hi - lo) / 2)[0]) * 1.5  # a hand is flat: 1.5 × its half-thickness
    return t, {"sphere": {"radius": f"{radius:.5f}"}}


# link name (side prefix l_/r_ dropped) → primitive; links not named here get no collision
# (after the merge: the upper arm is in shoulder_3, the foot in ankle_2, hip_3 in hip_2).
# Capsules, not cylinders, on the limbs: a cylinder's rim touching the floor makes one to four
# contact points that come and go as it rolls, a capsule one smooth one.
SHAPES = {"root_link": "box", "chest": "box", "head": "box", "hip_2": "box",
          "upper_leg": "capsule", "lower_leg": "capsule", "ankle_2": "box",
          "shoulder_3": "capsule", "forearm": "capsule", "hand": "sphere"}
KNEE_PAD_RADIUS = 0.055  # m: the knee's round front, about the knee axis


def primitives(robot: ET.Element, share: Path) -> None:
    """Replace every link's collision meshes with the primitive SHAPES names, in place, and
    add a knee pad: a sphere about each knee's axis, where the crawl kneels."""
    for link in robot.findall("link"):
        cols = link.findall("collision")
        name = link.get("name")
        kind = SHAPES.get(name.removeprefix("l_").removeprefix("r_"))
        pts = [mesh_points(c, share) for c in cols if c.find("geometry/mesh") is not None]
        for c in cols:
            link.remove(c)
        if kind is None or not pts:
            continue
        pts = np.vstack(pts)
        if name.endswith("lower_leg"):  # the shin below the knee pad: the pad is the knee
            pts = pts[np.linalg.norm(pts, axis=1) > 1.5 * KNEE_PAD_RADIUS]
        t, geom = fit_primitive(pts, kind)
        _add_collision(link, t, geom, f"{name}_collision")
        if name.endswith("lower_leg"):
            _add_collision(link, np.eye(4), {"sphere": {"radius": f"{KNEE_PAD_RADIUS}"}},
                           f"{name}_knee_pad")


def _add_collision(link, t, geom: dict, name: str) -> None:
    el = ET.SubElement(link, "collision", name=name)
    set_origin(el, t)
    g = ET.SubElement(el, "geometry")
    for tag, attrs in geom.items():
        ET.SubElement(g, tag, **attrs)


def _grouped(robot: ET.Element) -> None:
    """Each link's elements in the order inertial, visuals, collisions: Rerun's URDF reader
    (urdf-rs) refuses a link whose visuals are not one after the other."""
    order = {"inertial": 0, "visual": 1, "collision": 2}
    for link in robot.findall("link"):
        kids = sorted(link, key=lambda el: order.get(el.tag, 3))  # stable: keeps each group's
        for el in list(link):
            link.remove(el)
        link.extend(kids)


def _absolute_meshes(robot: ET.Element, share: Path) -> None:
    for mesh in robot.iter("mesh"):
        f = mesh.get("filename")
        if f.startswith("package://iCub/"):
            mesh.set("filename", str(share / f.removeprefix("package://iCub/")))


def build(urdf: Path | None = None) -> str:
    """The prepared URDF's text from the icub-models one."""
    urdf = urdf or source_urdf()
    tree = ET.parse(urdf)
    robot = tree.getroot()
    turn = np.eye(4)
    turn[:3, :3] = rot_z(math.pi)  # root_link x backward → the torso frame's x forward
    merge_fixed(robot, turn)
    primitives(robot, _share(urdf))
    _grouped(robot)
    _absolute_meshes(robot, _share(urdf))
    robot.set("name", "iCub")
    ET.indent(tree)
    return ('<?xml version="1.0"?>\n<!-- prepared by crawld.robots.icub.prepare from '
            f'{urdf}: fixed frames merged, primitive collisions -->\n'
            + ET.tostring(robot, encoding="unicode") + "\n")


def cache_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "crawld" / "icub"


def prepared() -> Path:
    """The prepared URDF's path, written on first use (and again when the source or this
    preparation changes: the file name carries a hash of both, and of the source's path, since
    the prepared file names its meshes by absolute path: two venvs must not share one)."""
    src = source_urdf()
    key = hashlib.sha1(src.read_bytes() + Path(__file__).read_bytes() + str(src.resolve()).encode()
                       + str(VERSION).encode()).hexdigest()[:12]
    out = cache_dir() / f"{MODEL}-{key}.urdf"
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(build(src))
        tmp.replace(out)  # atomic: two processes preparing at once both end with one file
    return out
