"""The PyBullet NAO really crawls under the paper's CPG, through the real `crawld sim` process
(the daemon and the bridge's world on the in-process link, default config): forward, straight,
in the crawl's phase pattern, and with torso pitch and roll on a limit cycle (Fig 9).

The gait tests run on `--link inproc`: the same messages as the two-process lockstep, which
tests/test_inproc_link.py holds to the same summaries; the zenoh path is tested end to end
elsewhere (test_daemon_e2e, test_sim_transport, test_sim_interrupt, test_telemetry_sim)."""

from __future__ import annotations

import json
import math
from concurrent.futures import ThreadPoolExecutor

import pytest

from crawld.core import phase, stability
from crawld.telemetry import stream as tm
from crawld.core.gaits import expected_lags
from tests.conftest import run_cli


SEEDS = [1, 2, 3]


def sim(*args: str, timeout: float = 600) -> dict:
    """`crawld sim --link inproc ... --json` as a process; its last stdout line."""
    r = run_cli("sim", "--link", "inproc", *args, "--json", timeout=timeout)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def sims(runs: dict, jobs: int = 2) -> dict:
    """{key: args} → {key: summary}, `jobs` `crawld sim` processes at a time (lockstep runs
    are deterministic, so running them side by side changes nothing but the wall time)."""
    with ThreadPoolExecutor(jobs) as ex:
        futures = {k: ex.submit(sim, *args) for k, args in runs.items()}
        return {k: f.result() for k, f in futures.items()}


@pytest.fixture(scope="module")
def crawled(recorded):
    """The first 60 s of the 120 s runs: a checkpoint says what a 60 s run would
    (tests/test_gait_tools.py), and the lockstep runs are deterministic."""
    return {s: recorded[s][0]["checkpoints"][0] for s in SEEDS}


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_crawls_at_least_3_m_forward_and_straight_in_60_s(seed, crawled):
    res = crawled[seed]
    assert res["fell"] is False
    assert res["distance_m"] >= 3.0, res  # forward: the sign matters (no hand lift → backward)
    assert abs(res["heading_change_deg"]) <= 15.0, res
    assert abs(res["lateral_m"]) <= 0.5, res
    err = phase.lag_error(res["phase_lags_deg"], expected_lags("crawl"))
    assert err <= 10.0, res["phase_lags_deg"]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """120 s per seed, recorded: {seed: (summary, .rrd path)}."""
    d = tmp_path_factory.mktemp("lc")
    res = sims({s: ("--seconds", "120", "--seed", str(s), "--checkpoints", "60",
                    "--rerun", f"save={d / f'{s}.rrd'}") for s in SEEDS})
    return {s: (res[s], d / f"{s}.rrd") for s in SEEDS}


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_torso_pitch_and_roll_stay_on_a_limit_cycle_over_120_s(seed, recorded):
    from crawld.telemetry import report

    res, rrd = recorded[seed]
    assert res["fell"] is False
    data = report.read(rrd, (tm.CPG_Y, tm.PITCH, tm.ROLL))
    y, pitch, roll = data[tm.CPG_Y], data[tm.PITCH], data[tm.ROLL]
    assert y.tick.tolist() == pitch.tick.tolist() == roll.tick.tolist()
    assert y.t[-1] - y.t[0] > 119.0  # lossless recording of the whole run
    lc = stability.limit_cycle(y.t, pitch.v[:, 0], roll.v[:, 0],
                               onsets=phase.swing_onsets(y.t, y.v[:, 0]), skip_s=10.0)
    assert len(lc["bounds"]) - 1 >= 50  # whole gait cycles after the first 10 s
    # cycle-to-cycle RMS variation within 10 % of the mean cycle's size (issue 5)
    assert lc["pitch_variation"] <= 0.10, lc["pitch_variation"]
    assert lc["roll_variation"] <= 0.10, lc["roll_variation"]
    # the cycle is a real oscillation, not a torso at rest
    amp = max(lc["pitch_mean"]) - min(lc["pitch_mean"])
    assert math.isfinite(amp) and amp > 0.5  # degrees

