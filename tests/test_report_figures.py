"""`crawld report` on a real recording: paper-style figures with content and the run's numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crawld.telemetry import report
from tests.conftest import run_cli
from tests.test_telemetry_recording import record

SECONDS = 20.0


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """20 s crawl-like run at 100 Hz logged every 2nd tick: 0.05 m/s, turning left 2°/s."""
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    record(path, int(SECONDS * 100), decimation=2, turn_rate=math.radians(2.0), noise=0.002)
    return path


def plotted(png) -> tuple[int, int, float, float]:
    """(width, height, fraction of non-background pixels, pixel std) of a PNG."""
    import matplotlib.image as mpimg

    img = mpimg.imread(png)[..., :3]
    h, w = img.shape[:2]
    ink = np.any(np.abs(img - 1.0) > 0.1, axis=2).mean()  # background is white
    return w, h, float(ink), float(img.std())


def test_report_command_writes_four_paper_figures_with_plotted_content(recording, tmp_path):
    out = tmp_path / "report"
    r = run_cli("report", str(recording), "--out", str(out))
    assert r.returncode == 0, r.stderr
    pngs = sorted(out.glob("*.png"))
    names = {p.name for p in pngs}
    assert {"fig3_phase_portraits.png", "fig7_cpg.png", "fig8_trajectory.png",
            "fig9_pitch_roll.png"} <= names
    for p in pngs:
        w, h, ink, sd = plotted(p)
        assert w >= 400 and h >= 300, p.name
        assert ink > 0.02 and sd > 0.05, f"{p.name} looks blank: ink {ink:.3f}, std {sd:.3f}"
        assert str(p) in r.stdout
    md = (out / "summary.md").read_text()
    for p in pngs:
        assert f"({p.name})" in md


def test_blank_canvas_fails_the_content_check(tmp_path):
    # the check above must be able to fail: an empty matplotlib figure is refused by it
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(8, 6), dpi=100)
    fig.savefig(tmp_path / "blank.png")
    plt.close(fig)
    _, _, ink, sd = plotted(tmp_path / "blank.png")
    assert ink <= 0.02 and sd <= 0.05


def test_summary_numbers_match_the_motion_that_was_recorded(recording, tmp_path):
    figs, res = report.make(recording, tmp_path / "r")
    dur = res["duration_s"]
    assert dur == pytest.approx(SECONDS - 0.02, abs=1e-6)
    assert res["samples"] == int(SECONDS * 100) // 2 and res["decimation"] == 2
    # 0.05 m/s along an arc turning 2°/s: chord along the initial heading, left of it
    turn = math.radians(2.0) * dur
    radius = 0.05 / math.radians(2.0)
    assert res["distance_m"] == pytest.approx(radius * math.sin(turn), rel=0.01)
    assert res["lateral_m"] == pytest.approx(radius * (1 - math.cos(turn)), rel=0.02)
    assert res["heading_change_deg"] == pytest.approx(2.0 * dur, rel=0.01)
    assert res["speed_mps"] == pytest.approx(res["distance_m"] / dur, abs=1e-4)  # rounded
    lags = res["phase_lags_deg"]
    assert lags["RArm"] == pytest.approx(180, abs=2) and lags["LLeg"] == pytest.approx(180, abs=2)
    assert min(lags["RLeg"], 360 - lags["RLeg"]) < 2
    lc = res["limit_cycle"]
    assert lc is not None and len(lc["pitch_cycles"]) >= 8
    assert lc["period_s"] == pytest.approx(1 / 0.8, rel=0.01)
    assert lc["pitch_variation"] < 0.1 and lc["roll_variation"] < 0.1
    assert res["telemetry_drops"] == 0
    md = (tmp_path / "r" / "summary.md").read_text()
    assert f"{res['distance_m']:.3f} m" in md and "roll cycle-to-cycle variation" in md


def test_report_on_a_missing_file_exits_1_naming_it(tmp_path):
    r = run_cli("report", str(tmp_path / "none.rrd"), "--out", str(tmp_path / "o"))
    assert r.returncode == 1
    assert "none.rrd" in r.stderr and "no such file" in r.stderr


def test_report_on_a_recording_without_crawld_entities_says_what_is_missing(tmp_path):
    import uuid

    import rerun as rr

    path = tmp_path / "other.rrd"
    rec = rr.RecordingStream("other", recording_id=uuid.uuid4())
    rec.save(str(path))
    rec.set_time("tick", sequence=0)
    rec.log("/something", rr.Scalars([1.0]))
    rec.flush()
    rec.disconnect()
    r = run_cli("report", str(path), "--out", str(tmp_path / "o"))
    assert r.returncode == 1
    assert "/cpg/x" in r.stderr
