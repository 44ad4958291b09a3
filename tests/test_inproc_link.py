"""The in-process link (crawld.link.inproc) is the two-process lockstep without the socket: the
same seed gives `crawld sim --link inproc` and `--link zenoh` the same summary, on either
engine, so the gait tests, sweeps and tuning may run on it. The 60 s seed-1 case of the issue
was checked by hand (docs/benchmarks.md); a short run with a turn and a checkpoint keeps
`make test` short and still exercises the controller's steering and the Recorder's cut. Both
summaries carry every DESIGN.md field and one tick per control period; Ctrl-C ends an in-process
run as it ends a two-process one."""

from __future__ import annotations

import argparse
import json
import signal
import subprocess

import pytest

from crawld import config
from crawld.tools.simrun import run_sim
from tests.conftest import run_cli, wait_for
from tests.test_telemetry_recording import RERUN

LINK_ONLY = ("realtime_factor", "loop", "link")  # what the link may change: time, not motion


def sim(*args: str) -> dict:
    r = run_cli("sim", "--seconds", "6", "--seed", "3", "--turn", "0.5", "--checkpoints", "3",
                *args, "--json", timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_inproc_and_zenoh_links_give_the_same_summary_for_the_same_seed(engine):
    over_zenoh = sim("--engine", engine)
    in_process = sim("--engine", engine, "--link", "inproc")
    assert (over_zenoh["link"], in_process["link"]) == ("zenoh", "inproc")
    for s in (over_zenoh, in_process):
        has_every_design_field_and_one_tick_per_period(s)
    for s in (over_zenoh, in_process):
        for key in LINK_ONLY:
            del s[key]
    # NaN lags (none expected) would compare unequal as floats: compare the JSON text
    assert json.dumps(in_process, sort_keys=True) == json.dumps(over_zenoh, sort_keys=True)


def has_every_design_field_and_one_tick_per_period(res: dict) -> None:
    for k in ("sim_seconds", "distance_m", "lateral_m", "speed_mps", "steady_speed_mps",
              "heading_change_deg", "fell", "max_roll_deg", "phase_lags_deg", "realtime_factor",
              "loop", "yaw_rate_dps", "yaw_rate_cmd_dps", "seed", "engine", "link"):
        assert k in res, k
    assert set(res["phase_lags_deg"]) == {"RArm", "LLeg", "RLeg"}
    lp = res["loop"]
    for k in ("rate_hz", "ticks", "overruns", "jitter_us", "compute_us"):
        assert k in lp
    for k in ("p50", "p99", "max"):
        assert k in lp["jitter_us"] and k in lp["compute_us"]
    assert lp["ticks"] == round(lp["rate_hz"] * res["sim_seconds"]) == 600


def test_sim_refuses_an_unknown_link_naming_the_allowed_ones():
    r = run_cli("sim", "--seconds", "1", "--link", "shm")
    assert r.returncode != 0
    assert "--link" in r.stderr and "zenoh" in r.stderr and "inproc" in r.stderr


def test_inproc_refuses_realtime_pacing_saying_it_is_lockstep_only():
    r = run_cli("sim", "--seconds", "1", "--link", "inproc", "--realtime")
    assert r.returncode == 1
    assert "lockstep only" in r.stderr


def test_run_sim_refuses_an_unknown_link_before_anything_starts():
    args = argparse.Namespace(seconds=1.0, link="shm", realtime=False)
    with pytest.raises(ValueError, match="--link 'shm': allowed: zenoh, inproc"):
        run_sim(args, config.load())


def test_interrupted_inproc_sim_prints_the_summary_so_far_and_leaves_a_valid_rrd(procs, tmp_path):
    rrd = tmp_path / "run.rrd"
    sim = procs("sim", "--link", "inproc", "--engine", "mujoco", "--seconds", "600",
                "--rerun", f"save={rrd}", "--json")
    size0 = wait_for(lambda: rrd.exists() and rrd.stat().st_size, timeout=120, every=0.1,
                     what="the recording")
    wait_for(lambda: rrd.stat().st_size > size0 + 300_000, timeout=120, every=0.1,
             what="ticks in the recording")
    sim.p.send_signal(signal.SIGINT)
    sim.p.wait(timeout=60)
    out = sim.output()
    assert sim.p.returncode == 128 + signal.SIGINT, out
    assert "Traceback" not in out, out
    res = json.loads(next(line for line in reversed(out.splitlines()) if line.startswith("{")))
    assert res["interrupted"] == "SIGINT" and res["link"] == "inproc"
    assert 0 < res["sim_seconds"] < 600
    r = subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
