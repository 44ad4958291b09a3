"""A bridge that freezes without closing anything (SIGSTOP: its sockets stay open, it just stops
talking) is caught by the daemon's bridge_timeout, and its liveliness token goes with the zenoh
link lease. Woken up again (SIGCONT), it reconnects and the robot crawls again."""

import os
import signal
import time

import pytest

from crawld.link.zsession import LEASE_MS

from ..conftest import wait_for
from . import CFG, Stack, ms

FREEZES = 5
FREEZE_S = 3 * CFG.daemon.bridge_timeout_ms / 1000


@pytest.fixture
def stack(procs):
    st = Stack(procs, "frozen")
    yield st
    for proc in (st.bridge, st.daemon):  # a stopped process cannot act on SIGTERM
        if proc is not None and proc.p.poll() is None:
            os.kill(proc.p.pid, signal.SIGCONT)
    st.close()


@pytest.mark.slow
def test_bridge_frozen_by_sigstop_faults_within_bridge_timeout_token_goes_within_the_lease(stack):
    obs, timeout_s = stack.obs, CFG.daemon.bridge_timeout_ms / 1000
    stack.start_bridge()
    stack.start_daemon()
    stack.wait_connected()
    stack.start_crawling()
    n_alive = len(obs.bridge_alive)
    os.kill(stack.bridge.p.pid, signal.SIGSTOP)
    try:
        st = wait_for(lambda: (lambda s: s if s and s["mode"] == "fault" else None)(obs.status()),
                      timeout=5, every=0.01, what="fault after SIGSTOP")
        assert st["fault"] == "bridge lost", st
        # measured from the last sample the frozen bridge sent, the daemon's own clock for it
        last = max(s.stamp_ns for t, s in obs.sensors) / 1e9
        silent = st["mode_since"] - last
        gone = wait_for(lambda: next((t for t, up in obs.bridge_alive[n_alive:] if not up), None),
                        timeout=3 * LEASE_MS / 1000, what="the frozen bridge's token gone")
        daemon_saw = wait_for(lambda: (lambda s: s if s and not s["bridge"]["alive"] else None)(
            obs.status()), timeout=3 * LEASE_MS / 1000, every=0.05, what="daemon: bridge not alive")
        print(f"\nSIGSTOP bridge: last sample → daemon fault 'bridge lost' {ms(silent)} ms "
              f"(bridge_timeout {CFG.daemon.bridge_timeout_ms:g} ms); → token gone at a third "
              f"peer {ms(gone - last)} ms (link lease {LEASE_MS} ms); daemon status alive="
              f"{daemon_saw['bridge']['alive']}")
        assert timeout_s <= silent <= timeout_s + 0.05  # a few ticks and zenoh hops
        assert gone - last <= 1.5 * LEASE_MS / 1000
    finally:
        os.kill(stack.bridge.p.pid, signal.SIGCONT)
    # woken up: the same process finds its peers again and the daemon drives it again
    stack.wait_connected(timeout=30)
    stack.start_crawling()


@pytest.mark.slow
def test_daemon_frozen_longer_than_bridge_timeout_does_not_call_a_live_bridge_lost(stack):
    """A daemon stalled by itself (SIGSTOP here; a GC pause or a starved CPU on a robot) wakes to
    a stale last sample while the bridge's newer ones wait in its own queue: that is not a lost
    bridge, and it crawls on."""
    obs = stack.obs
    stack.start_bridge()
    daemon = stack.start_daemon()
    stack.wait_connected()
    stack.start_crawling()
    for _ in range(FREEZES):
        os.kill(daemon.p.pid, signal.SIGSTOP)
        n = len(obs.sensors)
        wait_for(lambda: len(obs.sensors) > n and obs.sensors[-1][1].stamp_ns / 1e9
                 > obs.sensors[n][1].stamp_ns / 1e9 + FREEZE_S, what="the bridge going on alone")
        os.kill(daemon.p.pid, signal.SIGCONT)
        t0 = time.monotonic_ns()
        wait_for(lambda: obs.commands[-1][1].stamp_ns > t0, what="the daemon ticking again")
        st = obs.status()
        assert (st["mode"], st["fault"]) == ("crawling", ""), st
