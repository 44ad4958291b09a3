"""`crawld ctl` through a router, in the topology of a robot host that keeps its daemon a peer:
each daemon `crawld run --listen D --connect B --connect R`, its bridge connected to it only,
the operator's ctl connected to the router R only. Once with a plain router (no access
control, no gossip: the shipped router.json5's scouting), once with the router of `crawld acl`
(each daemon authenticated as daemon-R, the operator as bob). All real processes on loopback;
two robots, PyBullet bridges."""

from __future__ import annotations

import json
import time

import pytest

from crawld.tools.benches.fleetnet import COMMON

from .conftest import ctl_fleet, endpoint, fleet_modes, run_cli, wait_equal, wait_for

ROBOTS = ("nao1", "nao2")


@pytest.fixture(params=["plain", "acl"])
def lab(request, tmp_path, routers):
    """The router and what the operator passes ctl; `robot(name)` starts one robot's daemon
    and returns the command that starts its bridge (so a test decides when)."""
    if request.param == "plain":
        router, operator, confs = routers(), (), {}
    else:
        r = run_cli("acl", "--robots", ",".join(ROBOTS), "--operator", "bob=*",
                    "--out", str(tmp_path))
        assert r.returncode == 0, r.stderr
        router = routers(tmp_path)
        operator = ("--set", f"zenoh.config_file={tmp_path}/bob.json5")
        confs = {f"{who}-{name}": _peer_with_credentials(tmp_path, f"{who}-{name}")
                 for name in ROBOTS for who in ("daemon", "bridge")}
    return {"router": router, "ctl": ("--connect", router.endpoint, *operator),
            "confs": confs}


def _peer_with_credentials(out, user: str) -> tuple[str, ...]:
    """USER.json5 of `crawld acl` as a peer's config: its user and password, its endpoints
    from the command line. The daemon and its bridge connect to each other both ways, and a
    zenoh peer with credentials but no dictionary accepts no link: each checks the other's
    password, in a dictionary of that one user."""
    conf = json.loads((out / f"{user}.json5").read_text())
    conf["mode"] = "peer"
    del conf["connect"]
    who, robot = user.split("-", 1)
    other = f"{'bridge' if who == 'daemon' else 'daemon'}-{robot}"
    lines = [ln for ln in (out / "users.txt").read_text().splitlines()
             if ln.startswith(other + ":")]
    (out / f"{user}-peers.txt").write_text("\n".join(lines) + "\n")
    conf["transport"]["auth"]["usrpwd"]["dictionary_file"] = str(out / f"{user}-peers.txt")
    path = out / f"{user}-peer.json5"
    path.write_text(json.dumps(conf))
    return ("--set", f"zenoh.config_file={path}")


def start_daemon(procs, lab, robot: str) -> tuple[str, ...]:
    d_ep, b_ep = endpoint(), endpoint()
    procs("run", "--bridge", "sim", "--robot", robot, "--listen", d_ep, "--connect", b_ep,
          "--connect", lab["router"].endpoint, *COMMON, *lab["confs"].get(f"daemon-{robot}", ()))
    return ("bridge", "sim", "--realtime", "--robot", robot, "--listen", b_ep, "--connect", d_ep,
            *COMMON, *lab["confs"].get(f"bridge-{robot}", ()))


def ctl(lab, *args, timeout="5"):
    return run_cli("ctl", *lab["ctl"], "--timeout", timeout, *args)


def fleet(lab) -> dict:
    return ctl_fleet(*lab["ctl"], "--timeout", "3")


def modes(lab) -> dict:
    return fleet_modes(*lab["ctl"], "--timeout", "3")


@pytest.mark.slow
def test_ctl_through_the_router_starts_lists_commands_and_loses_each_robot_alone(lab, procs):
    bridge_cmds = {robot: start_daemon(procs, lab, robot) for robot in ROBOTS}
    # issued before the bridges start: the wait covers connecting, the route and the bridge
    starts = {robot: procs("ctl", *lab["ctl"], "--robot", robot, "--wait", "40", "start")
              for robot in ROBOTS}
    bridges = {robot: procs(*cmd) for robot, cmd in bridge_cmds.items()}
    for robot, start in starts.items():
        assert start.p.wait(timeout=60) == 0, (robot, start.output())

    r = ctl(lab, "--robot", "nao1", "status", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["mode"] in ("posture", "crawling"), r.stdout  # posture first
    crawling = {robot: ("crawling", "") for robot in ROBOTS}
    wait_equal(lambda: modes(lab), crawling, timeout=30, every=0.3,
               what="both crawling in ctl fleet")

    assert ctl(lab, "--robot", "nao1", "speed", "1.5").returncode == 0
    rows = fleet(lab)
    assert {r: rows[r]["speed"] for r in ROBOTS} == {"nao1": 1.5, "nao2": 1.0}, rows
    assert all(rows[r]["bridge_alive"] for r in ROBOTS), rows  # the daemon saw its token

    bridges["nao2"].kill()
    lost = wait_for(lambda: (lambda m: m if m.get("nao2", (None,))[0] == "fault" else None)(
        modes(lab)), timeout=30, every=0.3, what="nao2 faulted")
    assert lost == {"nao1": ("crawling", ""), "nao2": ("fault", "bridge lost")}, lost
    rows = fleet(lab)
    assert rows["nao1"]["bridge_alive"] and not rows["nao2"]["bridge_alive"], rows


def test_ctl_status_with_no_daemon_behind_the_router_waits_its_timeout_then_exits_2(lab):
    t0 = time.monotonic()
    r = ctl(lab, "--robot", "nao1", "status", timeout="3")
    took = time.monotonic() - t0
    assert r.returncode == 2 and "no daemon answered on crawl/nao1/status" in r.stderr, r.stderr
    assert took >= 2.5, took


def test_ctl_status_with_nothing_listening_waits_its_timeout_then_exits_2():
    t0 = time.monotonic()
    r = run_cli("ctl", "--connect", endpoint(), "--timeout", "3", "status")
    took = time.monotonic() - t0
    assert r.returncode == 2 and "no connection to" in r.stderr, r.stderr
    assert took >= 2.5, took
    r = run_cli("ctl", "--connect", endpoint(), "--timeout", "3", "fleet")
    assert r.returncode == 2 and "no robot seen" in r.stderr, r.stderr
