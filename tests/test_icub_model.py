"""The iCub's prepared simulation model against the icub-models URDF it is made from: the same
masses, the same inertia, the same joint frames, only primitive collisions (docs/icub.md)."""

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from crawld import robots
from crawld.robots.icub import joints, kinematics, prepare

SOURCE = prepare.source_urdf()
PREPARED = prepare.prepared()


def _links(path):
    return {el.get("name"): el for el in ET.parse(path).getroot().findall("link")}


def _inertia_only(path) -> str:
    """The URDF with its visual and collision shapes dropped (MuJoCo needs no mesh files)."""
    root = ET.parse(path).getroot()
    for link in root.findall("link"):
        for el in link.findall("visual") + link.findall("collision"):
            link.remove(el)
    for el in list(root):
        if el.tag not in ("link", "joint"):
            root.remove(el)
    # a free base, as the worlds give it (else MuJoCo fuses the waist into the world)
    world = ET.SubElement(root, "link", name="world")
    base = ET.SubElement(root, "joint", name="base", type="floating")
    ET.SubElement(base, "parent", link="world")
    ET.SubElement(base, "child", link="root_link")
    root.remove(world)
    root.insert(0, world)
    return ET.tostring(root, encoding="unicode")


def _compiled(path) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_string(_inertia_only(path))
    spec.compiler.fusestatic = True  # MuJoCo merges the fixed links: an independent merge
    return spec.compile()


def test_the_prepared_model_has_the_urdfs_32_revolute_joints_and_no_fixed_frames():
    src = ET.parse(SOURCE).getroot().findall("joint")
    out = ET.parse(PREPARED).getroot().findall("joint")
    assert sum(j.get("type") == "fixed" for j in src) == 180  # skin, IMU and F/T frames
    assert {j.get("type") for j in out} == {"revolute"}
    assert sorted(j.get("name") for j in out) == sorted(
        j.get("name") for j in src if j.get("type") == "revolute")
    assert len(_links(PREPARED)) == 33  # the waist and one link per joint


def test_total_mass_is_the_urdfs_33_kg():
    def total(path):
        return sum(float(el.find("inertial/mass").get("value"))
                   for el in _links(path).values() if el.find("inertial") is not None)

    assert total(SOURCE) == pytest.approx(33.0617, abs=1e-3)
    assert total(PREPARED) == pytest.approx(total(SOURCE), rel=1e-9)
    assert robots.get("icub").mass_kg == pytest.approx(total(SOURCE), abs=0.01)


def test_merged_masses_and_inertias_match_mujocos_own_fusion_of_the_urdf():
    """Our parallel-axis merge against MuJoCo's fusestatic of the published URDF: per body, the
    mass, the centre of mass and the inertia tensor in the world at the zero posture."""
    a, b = _compiled(SOURCE), _compiled(PREPARED)
    da, db = mujoco.MjData(a), mujoco.MjData(b)
    mujoco.mj_forward(a, da)
    mujoco.mj_forward(b, db)
    turn = np.diag([-1.0, -1.0, 1.0])  # the prepared base: root_link turned half a turn about z
    assert a.nbody == b.nbody == 34  # world + 33
    for i in range(1, a.nbody):
        name = a.body(i).name
        j = b.body(name).id
        assert b.body_mass[j] == pytest.approx(a.body_mass[i], rel=1e-6), name
        np.testing.assert_allclose(db.xipos[j], turn @ da.xipos[i], atol=1e-6, err_msg=name)

        def tensor(m, d, k):
            r = d.ximat[k].reshape(3, 3)
            return r @ np.diag(m.body_inertia[k]) @ r.T

        np.testing.assert_allclose(tensor(b, db, j), turn @ tensor(a, da, i) @ turn.T,
                                   atol=1e-7, err_msg=name)


def test_joint_frames_match_the_urdf_in_any_posture():
    """Each joint's position and axis in the base, from the URDF and from the prepared model
    (fixed joints composed on one side, merged on the other), for a random posture."""
    a, b = _compiled(SOURCE), _compiled(PREPARED)
    q = dict(zip(joints.NAMES, np.random.default_rng(3).uniform(-0.5, 0.5, len(joints.NAMES))))
    turn = np.diag([-1.0, -1.0, 1.0])
    da, db = mujoco.MjData(a), mujoco.MjData(b)
    for m, d in ((a, da), (b, db)):
        for n, v in q.items():
            d.qpos[m.jnt_qposadr[m.joint(n).id]] = v
        mujoco.mj_kinematics(m, d)
    for n in joints.NAMES:
        ia, ib = a.joint(n).id, b.joint(n).id
        np.testing.assert_allclose(db.xanchor[ib], turn @ da.xanchor[ia], atol=1e-6, err_msg=n)
        np.testing.assert_allclose(db.xaxis[ib], turn @ da.xaxis[ia], atol=1e-6, err_msg=n)
    # and crawld's own forward kinematics of the prepared model agrees with MuJoCo's
    f = kinematics.link_frames(q)
    for n in ("l_hand", "r_lower_leg", "head"):
        np.testing.assert_allclose(f[n][:3, 3], db.xpos[b.body(n).id], atol=1e-6, err_msg=n)


def test_collisions_are_primitives_with_spheres_on_hands_and_knees():
    kinds = {}
    for name, link in _links(PREPARED).items():
        for c in link.findall("collision"):
            kinds.setdefault(name, []).append(c.find("geometry")[0].tag)
    assert all(k in ("box", "capsule", "sphere") for ks in kinds.values() for k in ks)
    for s in "lr":
        assert "sphere" in kinds[f"{s}_hand"]
        assert kinds[f"{s}_lower_leg"] == ["capsule", "sphere"]  # shin and knee pad
        assert kinds[f"{s}_forearm"] == ["capsule"]
    assert sum(len(k) for k in kinds.values()) < 25  # the URDF: 37 meshes


def test_the_base_frame_is_crawlds_torso_frame_x_forward_y_left():
    f = kinematics.link_frames({})
    assert f["l_hand"][1, 3] > 0.05 and f["r_hand"][1, 3] < -0.05  # left is +y
    assert f["head"][2, 3] > 0.2  # up is +z
    q = {"l_hip_pitch": 1.4}  # the iCub's hip flexion: the thigh swings forward, +x
    assert kinematics.link_frames(q)["l_lower_leg"][0, 3] > 0.1


def test_preparing_again_writes_the_same_file(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    again = prepare.prepared()
    assert again.parent == tmp_path / "crawld" / "icub"
    assert again.read_text() == PREPARED.read_text()
    assert math.isclose(len(again.read_text()), len(PREPARED.read_text()))


def test_rerun_reads_the_prepared_model_for_the_3d_view():
    """The telemetry's 3D view draws the iCub from this file (crawld.telemetry.stream._Model):
    Rerun's URDF reader takes it, meshes and all 32 joints."""
    from crawld.telemetry.stream import _Model

    m = _Model(str(PREPARED), robots.get("icub").names)
    assert m.root == "root_link" and len(m.joints) == 32
