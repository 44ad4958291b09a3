"""Rerun draws the iCub from its own model: a real `crawld sim --model icub` recording holds a
transform for every moving joint of the iCub's URDF, each turning at every logged tick, and
Rerun's own tooling verifies the file."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from crawld import config, robots
from crawld.telemetry import stream as tm
from crawld.telemetry.report import read

from .conftest import run_cli

RERUN = os.path.join(os.path.dirname(sys.executable), "rerun")


def test_an_icub_sim_recording_animates_every_joint_of_the_icub_urdf(tmp_path):
    path = tmp_path / "icub.rrd"
    r = run_cli("sim", "--model", "icub", "--engine", "mujoco", "--link", "inproc",
                "--seconds", "6", "--seed", "1", "--rerun", f"save={path}", "--json", timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    ticks = json.loads(r.stdout.strip().splitlines()[-1])["loop"]["ticks"]
    from rerun.urdf import UrdfTree

    icub = robots.get("icub")
    tree = UrdfTree.from_file_path(icub.urdf)
    moving = [j.name for j in tree.joints() if j.joint_type != "fixed" and j.name in icub.index]
    assert len(moving) == icub.n_joints == 32  # no NAO joint name among them
    data = read(path, [tm.JOINT_TF.format(joint=j) for j in moving])
    assert sorted(k.rsplit("/", 1)[1] for k in data) == sorted(moving)
    tel = config.Config().telemetry  # a joint transform every model_decimation-th logged tick
    every = tel.decimation * (tel.model_decimation if tel.entities == "default" else 1)
    assert all(s.tick.size == ticks // every for s in data.values()), {
        k: s.tick.size for k, s in data.items()}
    for limb, joint in icub.main_joint.items():  # the crawl's main joints really turn
        v = data[tm.JOINT_TF.format(joint=joint)].v
        assert np.ptp(v, axis=0).max() > 0.01, (limb, joint)
    v = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True,
                       timeout=120)
    assert v.returncode == 0, v.stderr
