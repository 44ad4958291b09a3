"""`crawld bench fleet` as a process, small (2 robots, 2 s windows): every figure is in its
JSON, every robot's state arrived, the latencies are real numbers, and no process it started
is left. No timing thresholds: the figures themselves go to docs/benchmarks.md."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

from .conftest import ROOT, wait_for

TOPOLOGIES = ("direct", "one_router", "two_routers")


def _tagged(tag: str) -> list[str]:
    """Command lines of the processes whose environment carries the tag."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            if tag.encode() in (proc / "environ").read_bytes():
                found.append((proc / "cmdline").read_bytes().replace(b"\0", b" ").decode())
        except OSError:  # gone meanwhile, or not ours to read
            pass
    return found


def _latency(stats: dict) -> None:
    assert stats["n"] > 0, stats
    for k in ("p50_us", "p99_us", "max_us"):
        assert math.isfinite(stats[k]) and stats[k] > 0, stats
    assert stats["p50_us"] <= stats["p99_us"] <= stats["max_us"], stats


def _pair(fig: dict) -> None:
    _latency(fig["crawld"])
    _latency(fig["echo"])
    assert fig["failed"] == 0, fig
    assert math.isfinite(fig["ratio_p99"]) and fig["ratio_p99"] > 0, fig


@pytest.mark.slow
def test_bench_fleet_reports_every_figure_and_leaves_no_process():
    tag = f"crawld-fleet-test-{uuid.uuid4().hex}"
    r = subprocess.run([sys.executable, "-m", "crawld", "bench", "fleet", "--robots", "2",
                        "--seconds", "2", "--json"], cwd=ROOT, capture_output=True, text=True,
                       timeout=600, env={**os.environ, "CRAWLD_TEST_TAG": tag})
    left = _tagged(tag)
    assert left == [], f"processes left behind: {left}"
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.strip().splitlines()
    assert len(lines) > 2, r.stdout  # human lines first, the JSON last
    out = json.loads(lines[-1])

    assert sorted(out["command"]) == sorted(TOPOLOGIES)
    for t in TOPOLOGIES:
        _pair(out["command"][t])
    f = out["fleet"]
    assert f["robots"] == 2 and f["window_s"] > 0
    assert sorted(f["state_hz"]) == ["nao1", "nao2"]
    assert all(hz > 0 for hz in f["state_hz"].values()), f["state_hz"]
    assert f["state_hz_min"] == min(f["state_hz"].values())
    assert all(mode is not None for mode in f["modes"].values()), f["modes"]
    assert f["router_cpu_pct"] > 0 and f["robots_cpu_pct"] > 0 and f["router_idle_cpu_pct"] >= 0
    _pair(f["command"])


@pytest.mark.slow
def test_bench_fleet_stopped_midway_stops_what_it_started():
    tag = f"crawld-fleet-test-{uuid.uuid4().hex}"
    p = subprocess.Popen([sys.executable, "-m", "crawld", "bench", "fleet", "--robots", "2",
                          "--seconds", "2"], cwd=ROOT, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "CRAWLD_TEST_TAG": tag})
    try:
        # the first robot's daemon is up: the bench is in the middle of its first topology
        wait_for(lambda: any("crawld run" in c for c in _tagged(tag)), timeout=60,
                 every=0.1, what="the bench's first daemon")
        p.send_signal(signal.SIGTERM)
        assert p.wait(60) == 143, p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    left = _tagged(tag)
    assert left == [], f"processes left behind: {left}"
