"""A lab of four simulated NAOs (MuJoCo, realtime) through one crawld-router configured by
`crawld acl`: each robot's bridge and daemon with their own credentials, the operator's
`crawld ctl` and `ctl fleet` through the same router; all real processes on loopback."""

from __future__ import annotations

import json
import os

import pytest

from ..conftest import ROOT, ctl_fleet, fleet_modes, run_cli, wait_equal, wait_for

ROBOTS = ("nao1", "nao2", "nao3", "nao4")
TOML = os.path.join(ROOT, "deploy", "crawld.toml")  # as the units run: clients of the router
COMMON = ("--config", TOML, "--set", "loop.mlockall=false", "--set", "loop.rt_priority=0",
          "--set", "daemon.bridge_timeout_ms=1000")  # a loaded 2-core box starves realtime sims


@pytest.fixture
def lab(tmp_path, procs, routers):
    r = run_cli("acl", "--robots", ",".join(ROBOTS), "--operator", "bob=*", "--out",
                str(tmp_path))
    assert r.returncode == 0, r.stderr
    routers(tmp_path)
    bridges = {}
    for robot in ROBOTS:
        bridges[robot] = procs("bridge", "mujoco", "--realtime", "--robot", robot, *COMMON,
                               "--set", f"zenoh.config_file={tmp_path}/bridge-{robot}.json5")
        procs("run", "--bridge", "sim", "--robot", robot, *COMMON,
              "--set", f"zenoh.config_file={tmp_path}/daemon-{robot}.json5")
    return {"bob": ("--config", TOML, "--set", f"zenoh.config_file={tmp_path}/bob.json5"),
            "bridges": bridges}


def fleet(lab) -> dict:
    return ctl_fleet("--timeout", "2", *lab["bob"])


def modes(lab) -> dict:
    return fleet_modes("--timeout", "2", *lab["bob"])


@pytest.mark.slow
def test_four_robots_through_one_router_commanded_one_at_a_time_and_one_lost_alone(lab):
    for robot in ROBOTS:
        r = run_cli("ctl", "--robot", robot, "--wait", "90", *lab["bob"], "start")
        assert r.returncode == 0, (robot, r.stderr)
    crawling = {r: ("crawling", "") for r in ROBOTS}
    wait_equal(lambda: modes(lab), crawling, timeout=60, every=0.5, what="all four crawling")

    assert run_cli("ctl", "--robot", "nao1", *lab["bob"], "speed", "1.5").returncode == 0
    assert run_cli("ctl", "--robot", "nao3", *lab["bob"], "turn", "0.5").returncode == 0
    rows = fleet(lab)
    assert {r: (rows[r]["speed"], rows[r]["turn"]) for r in ROBOTS} == {
        "nao1": (1.5, 0.0), "nao2": (1.0, 0.0), "nao3": (1.0, 0.5), "nao4": (1.0, 0.0)}, rows

    lab["bridges"]["nao2"].kill()
    lost = wait_for(lambda: (lambda m: m if m.get("nao2", (None,))[0] == "fault" else None)(
        modes(lab)), timeout=30, every=0.3, what="nao2 faulted")
    assert lost["nao2"] == ("fault", "bridge lost"), lost
    assert {r: lost[r] for r in ("nao1", "nao3", "nao4")} == {
        r: ("crawling", "") for r in ("nao1", "nao3", "nao4")}, lost
    rows = fleet(lab)
    assert rows["nao2"]["bridge_alive"] is False and rows["nao1"]["bridge_connected"] is True
