"""A real 10 s `crawld sim --rerun save=...`: Rerun's tooling verifies it, its reader reads it
back with one row per logged tick, and `crawld report` turns it into the paper's figures."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from crawld.core import gaits
from crawld.telemetry import stream as tm
from crawld.config import TelemetryConfig
from crawld.telemetry.report import read
from tests.conftest import run_cli
from tests.test_report_figures import plotted
from tests.test_telemetry_recording import verify

DECIMATION = 3


@pytest.fixture(scope="module")
def sim_recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("sim") / "crawl.rrd"
    r = run_cli("sim", "--seconds", "10", "--seed", "1", "--json", "--rerun", f"save={path}",
                "--set", f"telemetry.decimation={DECIMATION}", timeout=600)
    assert r.returncode == 0, r.stderr
    return path, json.loads(r.stdout.strip().splitlines()[-1])


def test_sim_recording_verifies_and_has_every_logged_tick_of_cpg_joints_and_attitude(sim_recording):
    path, res = sim_recording
    v = verify(path)
    assert v.returncode == 0, v.stderr
    ticks = res["loop"]["ticks"]
    entities = [tm.CPG_X, tm.CPG_Y, tm.PITCH, tm.ROLL, tm.POSE]
    model = [tm.JOINT_TF.format(joint=j) for j in ("LShoulderPitch", "RHipPitch", "LElbowRoll")]
    data = read(path, entities + model)
    for e in entities:
        assert e in data, e
        assert len(data[e].tick) == math.ceil(ticks / DECIMATION), e
        assert np.all(np.diff(data[e].tick) == DECIMATION), e
    m = TelemetryConfig().model_decimation  # the default entity set thins the URDF joints
    for e in model:
        assert e in data, e
        assert len(data[e].tick) == math.ceil(math.ceil(ticks / DECIMATION) / m), e
        assert np.all(np.diff(data[e].tick) == DECIMATION * m), e
    assert data[tm.CPG_X].v.shape[1] == len(gaits.LIMBS)
    assert np.ptp(data[tm.CPG_X].v[-100:, 0]) > 1.0  # the CPG oscillates in the recording


def test_report_on_the_sim_recording_writes_four_figures_with_content(sim_recording, tmp_path):
    path, _ = sim_recording
    out = tmp_path / "report"
    r = run_cli("report", str(path), "--out", str(out))
    assert r.returncode == 0, r.stderr
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) >= 4
    for p in pngs:
        w, h, ink, sd = plotted(p)
        assert w >= 400 and h >= 300 and ink > 0.02, p.name
    assert (out / "summary.md").exists()


def test_the_daemon_records_the_simulated_joint_temperatures_at_up_to_ten_hz(sim_recording):
    path, res = sim_recording
    temp = read(path, [tm.TEMPERATURE])[tm.TEMPERATURE]
    from crawld.robots import NAO

    assert temp.v.shape[1] == NAO.n_joints and np.isfinite(temp.v).all()  # the sim has them all
    gap = float(np.median(np.diff(temp.t)))  # 10 Hz of robot time, on the logged ticks
    assert 0.1 - 1e-9 <= gap <= 0.1 + DECIMATION * 0.01 + 1e-9, gap
    peak = res["protect"]["peak_temperature_c"]
    hottest = max(peak, key=peak.get)  # the recording ends where the summary's peak is
    assert abs(temp.v[:, NAO.index[hottest]].max() - peak[hottest]) < 0.5, (hottest, peak[hottest])
