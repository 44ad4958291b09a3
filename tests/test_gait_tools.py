"""The tuning tools: crawld.tools.evaluate is the `crawld sim` control path (same seed, same numbers;
both on the in-process link, which tests/test_inproc_link.py holds to the zenoh one) and `crawld sweep` writes its grid as CSV and plots from parallel processes."""

from __future__ import annotations

import csv
import json

import matplotlib.image as mpimg
import pytest

from crawld import config
from crawld.tools import evaluate, sweep
from tests.conftest import run_cli


@pytest.mark.slow
def test_evaluate_gives_the_same_summary_as_crawld_sim_for_the_same_seed():
    r = run_cli("sim", "--seconds", "6", "--seed", "4", "--turn", "0.5", "--checkpoints", "3",
                "--link", "inproc", "--json", timeout=300)
    assert r.returncode == 0, r.stderr
    sim = json.loads(r.stdout.strip().splitlines()[-1])
    run = evaluate.run(config.load(), 6.0, seed=4, turn=0.5)
    keys = ("distance_m", "lateral_m", "heading_change_deg", "steady_speed_mps", "max_roll_deg",
            "phase_lags_deg", "fell", "sim_seconds", "pitch_variation", "roll_variation")
    for key in keys:
        assert run.summary[key] == sim[key], key
    # Fig 9's variation, cut at LArm's swing onsets after a third of the run (at most 10 s)
    lc = run.limit_cycle(skip_s=2.0)
    assert sim["pitch_variation"] == round(lc["pitch_variation"], 4) > 0
    assert sim["roll_variation"] == round(lc["roll_variation"], 4) > 0
    assert run.t.shape == (600,) and run.q.shape == (600, 26)
    # a checkpoint says what a run cut there would say (the gait tests read 60 s off 120 s)
    (first,) = sim["checkpoints"]
    cut = evaluate.run(config.load(), 3.0, seed=4, turn=0.5).summary
    same = lambda d: json.dumps({k: d[k] for k in keys}, sort_keys=True)  # noqa: E731 (NaN lags)
    assert same(first) == same(cut)


@pytest.mark.slow
def test_a_runs_head_is_the_shorter_run_arrays_and_summary():
    # crawld compare takes its speed-1 side run from the main run's start this way
    import numpy as np

    long = evaluate.run(config.load(), 6.0, seed=2, checkpoints=3.0)
    head, short = long.head(3.0), evaluate.run(config.load(), 3.0, seed=2)
    assert head.t.shape == short.t.shape == (300,)
    for name in ("t", "pose", "imu", "x", "y", "q", "q_cmd"):
        assert np.array_equal(getattr(head, name), getattr(short, name)), name
    keys = ("distance_m", "steady_speed_mps", "heading_change_deg", "phase_lags_deg", "fell",
            "sim_seconds", "pitch_variation")
    same = lambda d: json.dumps({k: d[k] for k in keys}, sort_keys=True)  # noqa: E731 (NaN lags)
    assert same(head.summary) == same(short.summary)
    with pytest.raises(ValueError, match="no checkpoint at 2 s"):
        long.head(2)


def test_sim_refuses_a_bad_duration_or_checkpoint_naming_the_flag_and_range():
    for args, flag in ((("--seconds", "-1"), "--seconds"), (("--seconds", "nan"), "--seconds"),
                       (("--seconds", "2", "--checkpoints", "3"), "--checkpoints"),
                       (("--seconds", "2", "--checkpoints", "0"), "--checkpoints")):
        r = run_cli("sim", *args)
        assert r.returncode == 1 and flag in r.stderr and "allowed" in r.stderr, r.stderr


@pytest.mark.slow
def test_sweep_writes_one_csv_row_per_grid_point_and_both_plots(tmp_path):
    out = tmp_path / "sw"
    r = run_cli("sweep", "--speeds", "0.5,1.0", "--turns", "0,1", "--seconds", "4",
                "--seeds", "1,2", "--jobs", "2", "--out", str(out), "--set", "turn.control=closed",
                timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert [(float(x["speed"]), float(x["turn"]), int(x["seed"])) for x in rows] == [
        (s, t, n) for s in (0.5, 1.0) for t in (0.0, 1.0) for n in (1, 2)]
    assert "stable speed range" in r.stdout
    cfg = config.load()
    assert float(rows[4]["omega_stance"]) == pytest.approx(cfg.cpg.omega_stance)
    assert float(rows[0]["omega_swing"]) == pytest.approx(0.5 * cfg.cpg.omega_swing)
    assert all(x["fell"] in ("True", "False") for x in rows)
    for name in ("speed_vs_omega.png", "turn_rate_vs_turn.png"):
        img = mpimg.imread(out / name)
        assert img.shape[0] > 100 and img.shape[1] > 100 and img.std() > 0  # a drawn figure
    assert "sweep" in r.stderr  # the progress bar
    assert "yaw-rate tracking" in r.stdout and (out / "tracking.md").exists()


def _tr(want, got, fell=False):
    return {"speed": 1.0, "turn": 1.0, "seed": 1, "yaw_rate_cmd_dps": want,
            "turn_rate_dps": got, "fell": fell, "steady_speed_mps": 0.1}


def test_tracking_holds_within_25_percent_or_0_3_dps_and_never_the_wrong_sense():
    assert sweep.tracked(_tr(2.0, 2.45)) and not sweep.tracked(_tr(2.0, 2.55))
    assert sweep.tracked(_tr(0.3, 0.55)) and not sweep.tracked(_tr(0.3, -0.05))  # wrong sense
    assert sweep.tracked(_tr(0.0, -0.2)) and not sweep.tracked(_tr(2.0, 2.0, fell=True))
    assert not sweep.tracked(_tr(None, 0.0))  # open loop: no set-point to track
    table = sweep.tracking_table([_tr(2.0, 2.1), {**_tr(2.0, 0.1), "seed": 2}])
    assert "| 1 | +1 | +2.00 | +2.10 | +0.10 ✗ |" in table


def _row(speed, turn=0.0, v=0.1, fell=False, lag=1.0):
    return {"speed": speed, "turn": turn, "steady_speed_mps": v, "fell": fell, "lag_error_deg": lag}


def test_stable_range_is_the_run_of_speeds_around_1_where_every_turn_and_seed_crawls():
    rows = [_row(0.2, v=-0.01), _row(0.4), _row(0.6), _row(0.6, turn=1.0), _row(1.0),
            _row(1.4), _row(1.4, turn=-1.0, lag=25.0), _row(1.8), _row(2.2, fell=True)]
    assert sweep.stable_range(rows) == (0.4, 1.0)  # 0.2 backward, 1.4 unlocked at turn -1
    rows += [_row(1.4, turn=-1.0)]  # a second seed does not excuse the first
    assert sweep.stable_range(rows) == (0.4, 1.0)
    assert sweep.stable_range([_row(2.0), _row(2.5), _row(3.0, v=None)]) == (2.0, 2.5)
    assert sweep.stable_range([_row(1.0, fell=True)]) is None


@pytest.mark.parametrize("args, message", [
    (["--speeds", "0,1"], "--speeds '0,1': allowed: comma-separated numbers in (0, 10]"),
    (["--turns", "2"], "--turns '2': allowed: comma-separated numbers in [-1, 1]"),
    (["--speeds", "fast"], "--speeds 'fast': allowed"),
    (["--jobs", "0"], "--jobs 0: allowed: 1 to 64"),
    (["--seeds", "1,x"], "--seeds '1,x': allowed: comma-separated integers"),
])
def test_sweep_refuses_bad_grids_naming_the_option(args, message, tmp_path):
    r = run_cli("sweep", *args, "--out", str(tmp_path / "x"), timeout=60)
    assert r.returncode == 1
    assert message in r.stderr
    assert not (tmp_path / "x").exists()


def test_sweep_speeds_take_a_range_with_its_end_included():
    speeds = sweep.parse_list("0.3:1.6:0.05", "speeds", 0.0, 10.0, lo_open=True)
    assert len(speeds) == 27 and speeds[:2] == [0.3, 0.35] and speeds[-1] == 1.6
    with pytest.raises(ValueError, match=r"--speeds '1:0:0.1': allowed: .* or A:B:STEP"):
        sweep.parse_list("1:0:0.1", "speeds", 0.0, 10.0, lo_open=True)
    with pytest.raises(ValueError, match="--speeds '0:1:0.5'"):  # 0 is outside (0, 10]
        sweep.parse_list("0:1:0.5", "speeds", 0.0, 10.0, lo_open=True)
