"""The bridge tells a daemon that ends its run on purpose (SIGTERM, the end of `crawld sim`)
from one that vanishes (SIGKILL): the daemon's query on bridge/daemon_end, answered before its
liveliness token goes, makes the first an INFO line; the second stays a WARNING. The bridge
holds the last targets either way. Real processes on loopback."""

from __future__ import annotations

import json
import signal

from crawld.link.zsession import open_session, query_json
from crawld.tools.benches.fleetnet import COMMON

from .conftest import endpoint, run_cli, wait_for

ROBOT = "nao"
GONE = "daemon liveliness token gone"
ENDED = "daemon ended its run"


def test_a_daemon_that_ends_its_run_is_no_warning_and_a_killed_one_still_is(procs):
    d_ep, b_ep = endpoint(), endpoint()
    bridge = procs("bridge", "sim", "--realtime", "--robot", ROBOT, "--listen", b_ep,
                   "--connect", d_ep, *COMMON)
    daemon = ("run", "--bridge", "sim", "--robot", ROBOT, "--listen", d_ep, "--connect", b_ep,
              *COMMON)
    s = open_session([], [b_ep])
    try:
        def bridge_status() -> dict:
            # a loaded box's deadlines: the realtime bridge answers late, not never
            res = query_json(s, f"crawl/{ROBOT}/bridge/status", None, 3.0)
            return res[1] if res and res[0] else {}

        d = procs(*daemon)
        wait_for(lambda: bridge_status().get("daemon_alive"), timeout=60, every=0.2,
                 what="the daemon's token at the bridge")
        assert d.stop(signal.SIGTERM, timeout=30) == 0
        wait_for(lambda: bridge_status().get("daemon_lost") == 1, timeout=30, every=0.1,
                 what="the deliberate end seen by the bridge")

        d = procs(*daemon)
        wait_for(lambda: bridge_status().get("daemon_alive"), timeout=60, every=0.2,
                 what="the second daemon's token at the bridge")
        d.kill()
        wait_for(lambda: bridge_status().get("daemon_lost") == 2, timeout=30, every=0.1,
                 what="the killed daemon's loss seen by the bridge")
    finally:
        s.close()
    bridge.stop()
    out = bridge.output()
    assert out.count(ENDED) == 1 and out.count(GONE) == 1, out
    assert out.index(ENDED) < out.index(GONE), out
    assert f"crawld.bridge WARNING {GONE}" in out


def test_a_normal_crawld_sim_ends_without_the_daemon_lost_warning():
    r = run_cli("sim", "--seconds", "1", "--json", timeout=300)
    assert r.returncode == 0, r.stderr
    assert "distance_m" in json.loads(r.stdout.strip().splitlines()[-1])
    assert GONE not in r.stderr, r.stderr
