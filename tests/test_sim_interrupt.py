"""`crawld sim` stopped early, as a user does with Ctrl-C or a supervisor with SIGTERM: it stops its
bridge, prints the summary of the time simulated, leaves a valid recording and exits 128 + the
signal, with no traceback and no process left behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess

import pytest

from crawld.config import Config

from .conftest import wait_for
from .test_telemetry_recording import RERUN


def _children(pid: int) -> list[int]:
    out = []
    for task in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{task}/children") as f:
            out += [int(c) for c in f.read().split()]
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.parametrize("sig, group", [(signal.SIGINT, False), (signal.SIGTERM, True)],
                         ids=["sigint-to-sim-alone", "sigterm-to-its-group"])
def test_interrupted_sim_prints_the_summary_so_far_and_leaves_a_valid_rrd(procs, tmp_path, sig,
                                                                          group):
    rrd = tmp_path / "run.rrd"
    sim = procs("sim", "--seconds", "600", "--rerun", f"save={rrd}", "--json")
    # ticks being recorded: the recording grows past what it holds before the first tick (the
    # robot's description and the blueprint)
    size0 = wait_for(lambda: rrd.exists() and rrd.stat().st_size, timeout=120, every=0.1,
                     what="the recording")
    wait_for(lambda: rrd.stat().st_size > size0 + 300_000, timeout=120, every=0.1,
             what="ticks in the recording")
    bridge = wait_for(lambda: _children(sim.p.pid), timeout=10, what="the bridge child")
    os.killpg(sim.p.pid, sig) if group else sim.p.send_signal(sig)
    sim.p.wait(timeout=60)
    out = sim.output()
    assert sim.p.returncode == 128 + sig, out
    assert "Traceback" not in out, out
    res = json.loads(next(line for line in reversed(out.splitlines()) if line.startswith("{")))
    assert res["interrupted"] == sig.name and 0 < res["sim_seconds"] < 600
    assert f"interrupted by {sig.name}" in out
    wait_for(lambda: not any(_alive(p) for p in bridge), timeout=15, what="the bridge gone")
    r = subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


def _policies(pid: int) -> set[int]:
    """The scheduling policy of every thread of process pid."""
    return {os.sched_getscheduler(int(t)) for t in os.listdir(f"/proc/{pid}/task")}


@pytest.mark.parametrize("link, realtime", [("inproc", False), ("zenoh", False),
                                            ("zenoh", True)])
def test_only_a_realtime_sim_runs_its_loop_sched_fifo(procs, tmp_path, link, realtime):
    # a lockstep sim never waits on the clock (on the inproc link its physics runs in the loop):
    # as SCHED_FIFO it took whole cores from every other process beside it
    rrd = tmp_path / "run.rrd"
    sim = procs("sim", "--link", link, "--seconds", "600", "--rerun", f"save={rrd}",
                *(["--realtime"] if realtime else []))
    size0 = wait_for(lambda: rrd.exists() and rrd.stat().st_size, timeout=120, every=0.1,
                     what="the recording")
    wait_for(lambda: rrd.stat().st_size > size0 + 300_000, timeout=120, every=0.1,
             what="ticks in the recording: the loop runs")
    loop = os.sched_getscheduler(sim.p.pid)  # the main thread runs the loop
    if not realtime:
        assert _policies(sim.p.pid) == {os.SCHED_OTHER}
    elif loop == os.SCHED_FIFO:
        assert os.sched_getparam(sim.p.pid).sched_priority == Config().loop.rt_priority
    else:
        pytest.skip("SCHED_FIFO refused on this machine: nothing to compare")
