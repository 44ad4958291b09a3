"""Generate crawld/robots/nao/description/nao.urdf (NAO H25 V5) from the published figures.

`python -m crawld.robots.nao.urdfgen` rewrites the file. Sources: link offsets from the NAO H25
documentation (crawld.robots.nao.kinematics), joint limits, velocities and efforts from crawld.robots.nao.joints (one
source of truth), masses, centres of mass and inertia tensors as published in the NaoH25V50
URDF of ros-naoqi nao_description. Torso is the root link (no massless base link); fingers,
sensor frames and the LHand/RHand joints are left out: the fists are fixed to the wrist links,
which carry the hand mass, as in the published URDF. Collision and visual shapes are primitives
sized to NAO (meshes are not redistributable), with a knee-pad sphere where the shin meets the
ground when crawling.
"""

from __future__ import annotations

import math
from pathlib import Path

from crawld.robots.nao import kinematics as k
from crawld.robots.nao import joints as robot

HALF_PI = math.pi / 2
S2 = math.sqrt(0.5)

# link: (mass kg, centre of mass xyz in the link frame, (ixx, ixy, ixz, iyy, iyz, izz) kg·m²)
INERTIALS: dict[str, tuple[float, tuple, tuple]] = {
    "torso": (1.04956, (-0.00413, 0, 0.04342),
              (0.00308361, 1.43116e-05, -3.30211e-05, 0.0028835, -2.70793e-05, 0.0015924)),
    "Neck": (0.07842, (-1e-05, 0, -0.02742),
             (1.60324e-05, 1.57e-09, 3.16276e-09, 1.70394e-05, -5.295e-08, 5.53372e-06)),
    "Head": (0.60533, (-0.00112, 0, 0.05258),
             (0.000957766, 8.78814e-06, 5.33702e-06, 0.000816836, -2.99579e-05, 0.000984976)),
    "LShoulder": (0.09304, (-0.00165, -0.02663, 0.00014),
                  (1.83025e-05, 2.06011e-06, 1.88776e-09, 1.39005e-05, -3.66592e-07, 2.01862e-05)),
    "RShoulder": (0.09304, (-0.00165, 0.02663, 0.00014),
                  (1.83025e-05, -2.06011e-06, 1.88776e-09, 1.39005e-05, 3.66592e-07, 2.01862e-05)),
    "LBicep": (0.15777, (0.02455, 0.00563, 0.0033),
               (8.7181e-05, -2.53381e-05, -1.4213e-05, 0.000274712, 4.71439e-07, 0.000241812)),
    "RBicep": (0.15777, (0.02455, -0.00563, 0.0033),
               (0.000103401, 5.48849e-05, -1.32643e-05, 0.00027077, 9.16707e-06, 0.000254529)),
    "LElbow": (0.06483, (-0.02744, 0, -0.00014),
               (5.59588e-06, 4.21e-09, 2.92241e-07, 2.66179e-05, -1.84e-09, 2.76294e-05)),
    "RElbow": (0.06483, (-0.02744, 0, -0.00014),
               (5.59588e-06, 4.21e-09, 2.92241e-07, 2.66179e-05, -1.84e-09, 2.76294e-05)),
    "LForeArm": (0.07761, (0.02556, 0.00281, 0.00076),
                 (2.46746e-05, 3.23152e-06, 1.58221e-06, 3.83837e-05, 1.39194e-07, 3.59708e-05)),
    "RForeArm": (0.07761, (0.02556, -0.00281, 0.00076),
                 (2.47331e-05, -3.2418e-06, 9.06451e-07, 3.84719e-05, -1.38804e-07, 3.59319e-05)),
    "l_wrist": (0.18533, (0.03434, -0.00088, 0.00308),
                (6.86477e-05, 1.15465e-07, -2.87254e-06, 0.000135756, 2.67539e-06, 0.000133228)),
    "r_wrist": (0.18533, (0.03434, 0.00088, 0.00308),
                (6.86477e-05, 1.13165e-05, -2.87254e-06, 0.000135756, 3.68003e-06, 0.000133228)),
    "LPelvis": (0.06981, (-0.00781, -0.01114, 0.02661),
                (2.3407e-05, 1.07922e-06, -1.76003e-06, 4.76355e-05, 2.76058e-06, 4.97021e-05)),
    "RPelvis": (0.06981, (-0.00781, 0.01114, 0.02661),
                (3.18766e-05, -1.07152e-06, -1.77295e-06, 5.18361e-05, -7.00664e-06, 5.39657e-05)),
    "LHip": (0.14053, (-0.01549, 0.00029, -0.00515),
             (2.38445e-05, -6.53605e-07, 7.12893e-06, 6.08246e-05, -2.14072e-07, 5.43691e-05)),
    "RHip": (0.14053, (-0.01549, -0.00029, -0.00515),
             (2.38475e-05, 6.12085e-07, 7.10235e-06, 6.0824e-05, 2.12392e-07, 5.43727e-05)),
    "LThigh": (0.38968, (0.00138, 0.00221, -0.05373),
               (0.000509844, 2.11296e-06, 5.64129e-05, 0.000465358, -7.91029e-06, 0.000301098)),
    "RThigh": (0.38968, (0.00138, -0.00221, -0.05373),
               (0.000510607, -2.02799e-06, 5.69893e-05, 0.0004665, 7.09563e-06, 0.000301333)),
    "LTibia": (0.30142, (0.00453, 0.00225, -0.04936),
               (0.000446171, 3.70584e-06, -3.09008e-05, 0.000388084, 6.01953e-06, 0.000185516)),
    "RTibia": (0.30142, (0.00453, -0.00225, -0.04936),
               (0.000446921, -3.96872e-06, -3.94009e-05, 0.000387711, -5.00034e-06, 0.000183741)),
    "LAnklePitch": (0.13416, (0.00045, 0.00029, 0.00685),
                    (3.22034e-05, -8.83212e-09, 4.27549e-06, 6.7943e-05, 2.84849e-07, 5.48269e-05)),
    "RAnklePitch": (0.13416, (0.00045, -0.00029, 0.00685),
                    (3.22017e-05, 4.68321e-08, 4.28821e-06, 6.79885e-05, -2.71089e-07, 5.48747e-05)),
    "l_ankle": (0.17184, (0.02542, 0.0033, -0.03239),
                (8.72911e-05, 8.71925e-06, -2.10563e-06, 0.000353024, 3.73459e-07, 0.000412846)),
    "r_ankle": (0.17184, (0.02542, -0.0033, -0.03239),
                (8.71513e-05, -8.53992e-06, -2.35184e-06, 0.000352156, -4.81708e-07, 0.000412125)),
}

# Primitive shapes per link (collision = visual): (kind, size, xyz, rpy). Cylinders lie along
# their z axis, hence rpy (0, π/2, 0) for the arm segments that run along x.
ALONG_X = (0, HALF_PI, 0)
SHAPES: dict[str, list[tuple]] = {
    "torso": [("box", (0.10, 0.14, 0.20), (-0.005, 0, 0.04), (0, 0, 0))],
    "Head": [("sphere", 0.065, (0, 0, 0.055), (0, 0, 0))],
    "Bicep": [("cylinder", (0.025, 0.09), (0.05, 0, 0), ALONG_X)],
    "ForeArm": [("cylinder", (0.02, 0.05), (0.03, 0, 0), ALONG_X)],
    # fist: palm box, sphere at the hand tip (HandOffsetX/Z) that meets the ground
    "wrist": [("box", (0.05, 0.044, 0.04), (0.03, 0, -0.006), (0, 0, 0)),
              ("sphere", 0.022, (k.HandOffsetX, 0, -k.HandOffsetZ), (0, 0, 0))],
    "Thigh": [("cylinder", (0.03, 0.07), (0, 0, -0.05), (0, 0, 0))],
    # knee pad at the knee joint: the part of the shin that carries the robot on all fours
    "Tibia": [("sphere", 0.03, (0, 0, 0), (0, 0, 0)),
              ("cylinder", (0.026, 0.08), (0, 0, -0.055), (0, 0, 0))],
    # foot box, sole at SoleHeight below the ankle
    "ankle": [("box", (0.16, 0.09, 0.02), (0.02, 0, -k.SoleHeight + 0.01), (0, 0, 0))],
}
COLOURS = {"torso": "white", "Head": "white", "wrist": "grey", "Tibia": "orange", "ankle": "grey"}


def _side_link(base: str, s: str) -> str:
    """URDF link name as in the published file (l_wrist, LThigh, ...)."""
    return f"{s.lower()}_{base}" if base in ("wrist", "ankle") else s + base


def joints() -> list[tuple[str, str, str, tuple, tuple]]:
    """(joint, parent link, child link, origin xyz, axis) in NAO's convention."""
    out = [("HeadYaw", "torso", "Neck", (0, 0, k.NeckOffsetZ), (0, 0, 1)),
           ("HeadPitch", "Neck", "Head", (0, 0, 0), (0, 1, 0))]
    for s, sy in (("L", 1), ("R", -1)):
        lk = lambda base: _side_link(base, s)  # noqa: E731
        out += [
            (s + "ShoulderPitch", "torso", lk("Shoulder"),
             (0, sy * k.ShoulderOffsetY, k.ShoulderOffsetZ), (0, 1, 0)),
            (s + "ShoulderRoll", lk("Shoulder"), lk("Bicep"), (0, 0, 0), (0, 0, 1)),
            (s + "ElbowYaw", lk("Bicep"), lk("Elbow"), (k.UpperArmLength, sy * k.ElbowOffsetY, 0),
             (1, 0, 0)),
            (s + "ElbowRoll", lk("Elbow"), lk("ForeArm"), (0, 0, 0), (0, 0, 1)),
            (s + "WristYaw", lk("ForeArm"), lk("wrist"), (k.LowerArmLength, 0, 0), (1, 0, 0)),
            # one motor drives both hips about the 45° axis; its y-z tilt mirrors left/right
            (s + "HipYawPitch", "torso", lk("Pelvis"), (0, sy * k.HipOffsetY, -k.HipOffsetZ),
             (0, S2, -sy * S2)),
            (s + "HipRoll", lk("Pelvis"), lk("Hip"), (0, 0, 0), (1, 0, 0)),
            (s + "HipPitch", lk("Hip"), lk("Thigh"), (0, 0, 0), (0, 1, 0)),
            (s + "KneePitch", lk("Thigh"), lk("Tibia"), (0, 0, -k.ThighLength), (0, 1, 0)),
            (s + "AnklePitch", lk("Tibia"), lk("AnklePitch"), (0, 0, -k.TibiaLength), (0, 1, 0)),
            (s + "AnkleRoll", lk("AnklePitch"), lk("ankle"), (0, 0, 0), (1, 0, 0)),
        ]
    return out


def _num(v: float) -> str:
    return f"{v:.9g}" if v != 0 else "0"


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _geometry(kind: str, size) -> str:
    if kind == "box":
        return f'<box size="{_vec(size)}"/>'
    if kind == "sphere":
        return f'<sphere radius="{_num(size)}"/>'
    return f'<cylinder radius="{_num(size[0])}" length="{_num(size[1])}"/>'


def _shape_key(link: str) -> str:
    for key in SHAPES:
        if link == key or link[1:] == key or link[2:] == key:
            return key
    return ""


def _link(name: str) -> str:
    mass, com, (ixx, ixy, ixz, iyy, iyz, izz) = INERTIALS[name]
    lines = [f'  <link name="{name}">',
             "    <inertial>",
             f'      <origin xyz="{_vec(com)}" rpy="0 0 0"/>',
             f'      <mass value="{_num(mass)}"/>',
             f'      <inertia ixx="{_num(ixx)}" ixy="{_num(ixy)}" ixz="{_num(ixz)}" '
             f'iyy="{_num(iyy)}" iyz="{_num(iyz)}" izz="{_num(izz)}"/>',
             "    </inertial>"]
    key = _shape_key(name)
    for kind, size, xyz, rpy in SHAPES.get(key, []):
        origin = f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>'
        geom = _geometry(kind, size)
        colour = COLOURS.get(key, "blue")
        lines += [f"    <visual>{origin}<geometry>{geom}</geometry>"
                  f'<material name="{colour}"/></visual>',
                  f"    <collision>{origin}<geometry>{geom}</geometry></collision>"]
    lines.append("  </link>")
    return "\n".join(lines)


def _joint(name: str, parent: str, child: str, xyz, axis) -> str:
    j = robot.JOINTS[robot.INDEX[name]]
    return "\n".join([
        f'  <joint name="{name}" type="revolute">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f'    <origin xyz="{_vec(xyz)}" rpy="0 0 0"/>',
        f'    <axis xyz="{_vec(axis)}"/>',
        f'    <limit lower="{_num(j.lower)}" upper="{_num(j.upper)}" '
        f'velocity="{_num(j.velocity)}" effort="{_num(j.effort)}"/>',
        "  </joint>"])


MATERIALS = {"white": "0.95 0.95 0.95 1", "grey": "0.4 0.4 0.45 1", "orange": "1 0.55 0.1 1",
             "blue": "0.25 0.45 0.85 1"}


def urdf() -> str:
    """The URDF text. Deterministic: the same figures always give the same bytes."""
    parts = ['<?xml version="1.0"?>',
             "<!-- Generated by `python -m crawld.robots.nao.urdfgen` from the published NAO H25 V5 figures;"
             " do not edit by hand. -->",
             '<robot name="NaoH25V50">']
    parts += [f'  <material name="{n}"><color rgba="{c}"/></material>' for n, c in MATERIALS.items()]
    parts.append(_link("torso"))
    for name, parent, child, xyz, axis in joints():
        parts.append(_joint(name, parent, child, xyz, axis))
        parts.append(_link(child))
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def main() -> int:
    path = Path(__file__).parent / "description" / "nao.urdf"
    path.write_text(urdf())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
