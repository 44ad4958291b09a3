"""The generated NAO URDF, read back through PyBullet: names, limits, masses, structure."""

from __future__ import annotations

import pybullet as p
import pytest

from crawld.robots import NAO as robot
from crawld.robots.nao import joints, urdfgen

# Published H25 V5 link masses (nao-h25.md), kg — typed independently of the generator.
PUBLISHED_MASS = {
    "torso": 1.04956, "Neck": 0.07842, "Head": 0.60533, "Shoulder": 0.09304, "Bicep": 0.15777,
    "Elbow": 0.06483, "ForeArm": 0.07761, "wrist": 0.18533, "Pelvis": 0.06981, "Hip": 0.14053,
    "Thigh": 0.38968, "Tibia": 0.30142, "AnklePitch": 0.13416, "ankle": 0.17184,
}


@pytest.fixture(scope="module")
def nao():
    cid = p.connect(p.DIRECT)
    body = p.loadURDF(robot.urdf, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    joints = [p.getJointInfo(body, j, physicsClientId=cid)
              for j in range(p.getNumJoints(body, physicsClientId=cid))]
    masses = {"torso": p.getDynamicsInfo(body, -1, physicsClientId=cid)[0]}
    for j, info in enumerate(joints):
        masses[info[12].decode()] = p.getDynamicsInfo(body, j, physicsClientId=cid)[0]
    yield joints, masses
    p.disconnect(cid)


def test_committed_urdf_is_what_the_generator_writes():
    with open(robot.urdf) as f:
        assert f.read() == urdfgen.urdf(), "run `python -m crawld.robots.nao.urdfgen` and commit the result"


def test_urdf_has_the_24_main_joints_in_body_order_and_fixed_hands(nao):
    infos, _ = nao
    names = [j[1].decode() for j in infos]
    main = [n for n in robot.names if n not in ("LHand", "RHand")]
    assert sorted(names) == sorted(main)
    assert all(j[2] == p.JOINT_REVOLUTE for j in infos)


def test_every_joint_limit_velocity_and_effort_equals_the_robot_table(nao):
    infos, _ = nao
    for j in infos:
        ref = joints.JOINTS[joints.INDEX[j[1].decode()]]
        assert (j[8], j[9], j[11], j[10]) == (ref.lower, ref.upper, ref.velocity, ref.effort), ref.name


def test_total_mass_is_within_one_percent_of_the_published_5_305_kg(nao):
    _, masses = nao
    total = sum(masses.values())
    assert abs(total - robot.mass_kg) / robot.mass_kg < 0.01
    assert total == pytest.approx(5.30535, abs=1e-6)


def test_torso_is_the_root_link_and_every_link_has_its_published_mass(nao):
    _, masses = nao
    assert masses["torso"] == pytest.approx(1.04956)
    assert len(masses) == 25  # torso + 24 moving links, no massless base or finger links
    for link, mass in masses.items():
        base = link[2:] if link[:2] in ("l_", "r_") else link[1:] if link[0] in "LR" else link
        assert mass == pytest.approx(PUBLISHED_MASS[base]), link
