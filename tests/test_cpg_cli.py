"""`crawld cpg` and `crawld bench cpg` as real processes: CSV columns, printed figures, --set."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from crawld.config import CpgConfig
from tests.conftest import run_cli

COLUMNS = "t,x_LArm,y_LArm,x_RArm,y_RArm,x_LLeg,y_LLeg,x_RLeg,y_RLeg"
NO_FEEDBACK = ("--set", "feedback.fast=false", "--set", "feedback.stop=false")


def test_cpg_command_writes_the_design_columns_and_prints_the_figures(tmp_path):
    out = tmp_path / "t.csv"
    r = run_cli("cpg", "--seconds", "40", "--out", str(out))
    assert r.returncode == 0, r.stderr
    lines = out.read_text().splitlines()
    assert lines[0] == COLUMNS
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (40001, 9)
    np.testing.assert_allclose(np.diff(data[:, 0]), 0.001, atol=1e-9)
    assert data[-1, 0] == pytest.approx(40.0)
    assert np.abs(data[:, 1:]).max() < 3  # oscillating, bounded
    text = r.stdout
    for word in ("period", "duty factor", "lag RArm", "lag LLeg", "lag RLeg"):
        assert word in text


def _summary(*args: str) -> dict:
    r = run_cli("cpg", "--seconds", "40", "--json", *NO_FEEDBACK, *args)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_doubling_both_omegas_halves_the_printed_period():
    base = CpgConfig()
    normal = _summary()
    fast = _summary("--set", f"cpg.omega_stance={2 * base.omega_stance!r}",
                    "--set", f"cpg.omega_swing={2 * base.omega_swing!r}")
    assert normal["period_s"] == pytest.approx(math.pi / base.omega_stance + math.pi / base.omega_swing, rel=0.03)
    assert fast["period_s"] / normal["period_s"] == pytest.approx(0.5, rel=0.02)  # 0.498
    assert set(normal["phase_lags_deg"]) == {"RArm", "LLeg", "RLeg"}
    assert normal["lag_error_deg"] < 1.0
    stance = (1 / base.omega_stance) / (1 / base.omega_stance + 1 / base.omega_swing)
    assert abs(normal["duty_factor"] - stance) < 0.03


def test_cpg_command_refuses_bad_arguments_naming_them(tmp_path):
    r = run_cli("cpg", "--seconds", "-1")
    assert r.returncode == 1 and "--seconds" in r.stderr and "allowed" in r.stderr
    r = run_cli("cpg", "--gait", "gallop")
    assert r.returncode == 1 and "gallop" in r.stderr and "crawl" in r.stderr
    r = run_cli("cpg", "--set", "cpg.omega_swing=-3")
    assert r.returncode == 1 and "cpg.omega_swing" in r.stderr
    r = run_cli("cpg", "--seconds", "2", "--out", str(tmp_path / "no" / "such" / "dir.csv"))
    assert r.returncode == 1 and "--out" in r.stderr


def test_bench_cpg_reports_both_timings_as_json():
    r = run_cli("bench", "cpg", "--seconds", "5", "--json")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    for key in ("tick_us", "baseline_tick_us"):
        assert res[key]["p50"] > 0 and res[key]["p99"] >= res[key]["p50"]
    assert res["ratio"] > 1  # no timing threshold here: that is the benchmark's job
    assert res["max_abs_diff_vs_baseline"] < 1e-12
    assert res["substeps"] == 10
