"""`crawld ctl fleet`: every robot on the network in one table, from the daemons' liveliness
tokens and one wildcard status query; two daemons as real processes on loopback."""

import json
import signal

from .conftest import endpoint, run_cli, wait_for


def fleet(*eps, timeout=3.0):
    connect = [a for ep in eps for a in ("--connect", ep)]
    return run_cli("ctl", "fleet", "--json", "--timeout", str(timeout), *connect)


def rows(*eps) -> dict:
    r = fleet(*eps)
    if r.returncode != 0:
        return {}
    return {row["robot"]: row for row in json.loads(r.stdout.strip().splitlines()[-1])["robots"]}


def with_status(*eps, names=("nao1", "nao2")) -> dict:
    """The rows once each named robot is listed with its status (a loaded box may answer a
    status after the fleet's timeout: the row is then listed without it)."""
    def complete():
        r = rows(*eps)
        return r if all("speed" in r.get(n, {}) for n in names) else None
    return wait_for(complete, timeout=30, every=0.2, what=f"{names} with their status")


def test_fleet_lists_each_robot_and_a_command_to_one_changes_only_that_one(procs):
    ep1, ep2 = endpoint(), endpoint()
    procs("run", "--bridge", "sim", "--robot", "nao1", "--listen", ep1)
    d2 = procs("run", "--bridge", "sim", "--robot", "nao2", "--listen", ep2)
    both = with_status(ep1, ep2)
    for name in ("nao1", "nao2"):
        row = both[name]
        assert row["daemon"] is True and row["mode"] == "idle" and row["fault"] == ""
        assert row["bridge_connected"] is False and row["bridge_alive"] is False  # no bridge
        assert row["speed"] == 1.0 and row["turn"] == 0.0

    r = run_cli("ctl", "--robot", "nao1", "--connect", ep1, "speed", "1.5")
    assert r.returncode == 0, r.stderr
    now = with_status(ep1, ep2)
    assert (now["nao1"]["speed"], now["nao2"]["speed"]) == (1.5, 1.0), now

    assert d2.stop(signal.SIGTERM) == 0, d2.output()
    gone = wait_for(lambda: (lambda r: r if r and "nao2" not in r else None)(rows(ep1, ep2)),
                    timeout=15, every=0.2, what="nao2 gone from the fleet")
    assert set(gone) == {"nao1"}


def test_fleet_with_no_robot_on_the_network_exits_2():
    r = fleet(endpoint(), timeout=0.5)
    assert r.returncode == 2 and "no robot seen" in r.stderr, (r.stdout, r.stderr)
