"""`crawld compare`: the paper's NAO-versus-iCub comparison (Table I, Fig 5, 7, 9, §III-B's stop
transition) made from real runs of both robots."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from .conftest import run_cli
from crawld import robots
from crawld.core import stopping
from crawld.tools import dof

FILES = ("summary.md", "fig5_snapshots.png", "fig7_cpg.png", "fig9_pitch_roll.png")


# --- Table I: the counting rule ---------------------------------------------------------------
def test_table_one_counts_nao_from_its_urdf_as_the_paper_does():
    t = dof.urdf_table(robots.get("nao").urdf)
    assert t["counts"] == dof.PAPER["nao"] == {"Head": 2, "Arm": 5, "Torso": 0, "Leg": 6}
    # HipYawPitch is one motor under both hips, a joint in each leg's model: once per leg
    assert "LHipYawPitch" in t["joints"]["Leg"]


def test_table_one_counts_the_icub_models_urdf_as_the_paper_does():
    icub_models = pytest.importorskip("icub_models")
    t = dof.urdf_table(icub_models.get_model_file("iCubGazeboV2_5"))
    assert t["counts"] == dof.PAPER["icub"] == {"Head": 3, "Arm": 7, "Torso": 3, "Leg": 6}
    assert t["joints"]["Torso"] == ["torso_pitch", "torso_roll", "torso_yaw"]


def test_table_one_leaves_out_eyes_and_fingers_and_counts_a_limb_once():
    joints = ["neck_pitch", "neck_roll", "neck_yaw", "eyes_tilt", "eyes_version",
              "torso_yaw", *(f"{s}_{j}" for s in "lr" for j in
                             ("shoulder_pitch", "elbow", "wrist_yaw", "hand_finger", "thumb_oppose",
                              "hip_pitch", "knee", "ankle_roll"))]
    t = dof.table(joints)
    assert t["counts"] == {"Head": 3, "Arm": 3, "Torso": 1, "Leg": 3}
    assert set(t["not_counted"]) == {"eyes_tilt", "eyes_version", "l_hand_finger",
                                     "r_hand_finger", "l_thumb_oppose", "r_thumb_oppose"}


def test_table_one_refuses_limbs_whose_sides_differ():
    with pytest.raises(ValueError, match="Arm: left has 2 joints, right 1"):
        dof.table(["l_shoulder_pitch", "l_elbow", "r_shoulder_pitch"])


# --- the stop transition, measured --------------------------------------------------------------
def test_stop_measure_is_zero_for_a_limb_held_while_its_counterpart_swings():
    t = np.linspace(0, 10, 2001)
    ph = 2 * np.pi * t  # 1 Hz; counterparts half a cycle apart, stance y >= 0 about 3/4 of it
    y = np.stack([np.sin(ph + o) + 0.7 for o in (0, np.pi, np.pi, 0)], axis=1)
    opp = y[:, [1, 0, 3, 2]]
    stroke = np.cumsum(np.where(opp >= 0, 1.0, 0.0), axis=0) * 1e-3  # moves only then
    held = stopping.held_motion(t, stroke, y, since=2.0)
    assert held["ratio"] == 0.0 and all(v > 0 for v in held["stroke_dps"].values())
    moving = stopping.held_motion(t, np.stack([t] * 4, axis=1), y, since=2.0)
    assert moving["ratio"] == pytest.approx(1.0)


# --- bad input ------------------------------------------------------------------------------------
def test_compare_has_no_model_shorthand_its_robots_are_named_in_models(tmp_path):
    # `--model icub` was taken (the other commands' shorthand) and ignored, or abbreviated
    # --models: the run was not the one asked for
    out = tmp_path / "cmp"
    r = run_cli("compare", "--model", "icub", "--models", "nao", "--out", str(out))
    assert r.returncode == 2 and "unrecognized arguments: --model icub" in r.stderr, r.stderr
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    (["--models", "nao,foo"], r"unknown model 'foo': allowed: .*nao"),
    (["--models", "nao,nao"], r"each model once"),
    (["--models", "nao", "--seconds", "2"], r"--seconds 2.0: allowed: 5 to 3600"),
    (["--models", "nao", "--seconds", "nan"], r"--seconds nan: allowed"),
])
def test_compare_refuses_bad_input_naming_what_is_allowed_and_writes_nothing(tmp_path, args,
                                                                                message):
    out = tmp_path / "cmp"
    r = run_cli("compare", *args, "--out", str(out))
    assert r.returncode == 1
    assert re.search(message, r.stderr), r.stderr
    assert not out.exists()


# --- the comparison from two real runs ------------------------------------------------------------
def _png(path: Path) -> np.ndarray:
    import matplotlib.image as mpimg

    return mpimg.imread(str(path))


@pytest.mark.slow
@pytest.mark.skipif("icub" not in robots.available(),
                    reason="needs the iCub robot (crawld/robots/icub, branch icub): passes once "
                           "the lead has merged it")
def test_compare_nao_icub_writes_table_one_figures_and_summaries_from_the_runs(tmp_path):
    out = tmp_path / "cmp"
    r = run_cli("compare", "--models", "nao,icub", "--seconds", "8", "--seed", "1",
                "--out", str(out), "--json", timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert list(res) == ["models", "files"] and list(res["models"]) == ["nao", "icub"]
    assert sorted(Path(f).name for f in res["files"]) == sorted(FILES)
    for name in FILES:
        assert (out / name).is_file() and (out / name).stat().st_size > 0
    for m in ("nao", "icub"):
        s = res["models"][m]  # each the robot's `crawld sim` summary
        assert s["sim_seconds"] == pytest.approx(8.0) and s["seed"] == 1
        assert {"steady_speed_mps", "phase_lags_deg", "fell", "loop"} <= set(s)
        assert s["compare"]["table1"] == dof.PAPER[m]
        assert math.isfinite(s["compare"]["period_s"])
    md = (out / "summary.md").read_text()
    # Table I: rows Head, Arm, Torso, Leg; one column per robot; the paper's counts
    rows = {ln.split("|")[1].strip(): ln for ln in md.splitlines() if ln.startswith("| ")}
    assert rows["part"].split("|")[2:4] == [" nao ", " icub "]
    for part, (nao, icub) in {"Head": (2, 3), "Arm": (5, 7), "Torso": (0, 3), "Leg": (6, 6)}.items():
        cells = [c.strip() for c in rows[part].split("|")[2:4]]
        assert cells[0].endswith(f"/ {nao}") and cells[1].endswith(f"/ {icub}"), rows[part]
    for m in ("nao", "icub"):  # the numbers are the runs'
        assert f"{res['models'][m]['steady_speed_mps']:.4f} m/s" in md
    assert "feedback.stop=false" in md and "strictly increasing" in md
    # figures: real images of the runs, not blank canvases
    snaps = _png(out / "fig5_snapshots.png")
    assert snaps.shape[0] >= 400 and snaps.shape[1] >= 1000
    top, bottom = snaps[: snaps.shape[0] // 2], snaps[snaps.shape[0] // 2:]
    assert top.std() > 0.05 and bottom.std() > 0.05  # a row of frames per robot
    for name in ("fig7_cpg.png", "fig9_pitch_roll.png"):
        img = _png(out / name)
        assert img.shape[0] >= 600 and img.shape[1] >= 800 and img.std() > 0.05
