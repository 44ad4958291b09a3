"""A bridge that freezes without closing anything (SIGSTOP: its sockets stay open, it just stops
talking) is caught by the daemon's bridge_timeout, and its liveliness token goes with the zenoh
link lease. Woken up again (SIGCONT), it reconnects and the robot crawls again."""

import os
import signal

import pytest

from crawld.zsession import LEASE_MS

from ..conftest import wait_for
from . import CFG, Stack, ms


@pytest.fixture
def stack(procs):
    st = Stack(procs, "frozen")
    yield st
    if st.bridge is not None and st.bridge.p.poll() is None:
        os.kill(st.bridge.p.pid, signal.SIGCONT)  # a stopped process cannot act on SIGTERM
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
