"""SIGKILL one side ten times mid-crawl. Bridge killed: the daemon reports the loss at once,
never dies and crawls again behind a restarted bridge. Daemon killed: the sim bridge's watchdog
stops taking new targets and holds the last ones."""

import time

import pytest

from ..conftest import wait_for
from . import CFG, SLACK_TIMEOUT, Stack, ms, sigkill, summary

KILLS = 10
# what is measured is a loss or a hold, not the posture: each of the 20 starts reaches the crawl
# posture in 0.5 s instead of daemon.posture_s's 2 s (30 s less of a serial test pass)
QUICK = ("--set", "daemon.posture_s=0.5")


@pytest.fixture
def stack(procs):
    st = Stack(procs, "kill")
    yield st
    st.close()


@pytest.mark.slow
def test_bridge_sigkilled_mid_crawl_ten_times_loss_reported_within_200_ms_daemon_crawls_again(stack):
    obs = stack.obs
    daemon = stack.start_daemon(*SLACK_TIMEOUT, *QUICK)  # the loss is seen through the liveliness token
    loss, token = [], []
    for i in range(KILLS + 1):
        stack.start_bridge()
        stack.wait_connected()
        stack.start_crawling()  # crawls again behind the new bridge
        if i == KILLS:
            break
        n_alive = len(obs.bridge_alive)
        killed = sigkill(stack.bridge)
        st = wait_for(lambda: (lambda s: s if s and s["mode"] == "fault" else None)(obs.status()),
                      timeout=5, every=0.01, what="fault after the bridge was killed")
        assert st["fault"] == "bridge lost" and not st["bridge"]["connected"], st
        loss.append(ms(st["mode_since"] - killed))
        gone = wait_for(lambda: next((t for t, up in obs.bridge_alive[n_alive:] if not up), None),
                        timeout=5, what="the bridge's liveliness token gone")
        token.append(ms(gone - killed))
        assert daemon.p.poll() is None, daemon.tail(200)
    print(f"\nbridge SIGKILL → daemon fault 'bridge lost' (mode_since): {summary(loss)}: {loss}")
    print(f"bridge SIGKILL → its liveliness token gone (seen by a third peer): {summary(token)}")
    assert all(0 <= d <= 200 for d in loss), loss


@pytest.mark.slow
def test_daemon_sigkilled_mid_crawl_ten_times_bridge_holds_the_last_targets_within_200_ms(stack):
    obs = stack.obs
    # the hold is what is measured: it must outlast a new daemon's start-up on a loaded box
    # (past relax_after_s the bridge relaxes the robot, as it should, and it sinks to the floor)
    bridge = stack.start_bridge("--set", "bridge.relax_after_s=60")
    hold = []
    for i in range(KILLS):
        started = time.monotonic_ns()
        stack.start_daemon(*SLACK_TIMEOUT, *QUICK)  # what is measured here is the bridge's watchdog
        stack.wait_connected()
        stack.start_crawling()
        killed = sigkill(stack.daemon)
        b = wait_for(lambda: (lambda s: s if s and s["watchdog_applied"] == "hold"
                              and s["watchdog_since"] > killed else None)(obs.bridge_status()),
                     timeout=5, every=0.02, what="watchdog hold")
        hold.append(ms(b["watchdog_since"] - killed))
        # frozen: every sample from the hold on says the last command is the one applied
        since = b["watchdog_since"]
        wait_for(lambda: obs.sensors[-1][1].stamp_ns / 1e9 > since + 0.3, what="samples in hold")
        frozen = [s for _, s in obs.sensors if since <= s.stamp_ns / 1e9 <= since + 0.3]
        # the last command the observer saw, or one after it that the kill cut off on its way
        # to the observer but not to the bridge (seen in CI: the bridge held 269, obs saw 268)
        last = max(c.seq for _, c in obs.commands if c.stamp_ns > started)
        acks = sorted({s.ack for s in frozen})
        assert len(acks) == 1 and last <= acks[0] <= last + 1, (acks, last)
        assert bridge.p.poll() is None, bridge.tail(200)
    print(f"\ndaemon SIGKILL → bridge watchdog hold applied (watchdog_since, watchdog "
          f"{CFG.bridge.watchdog_ms:g} ms): {summary(hold)}: {hold}")
    assert all(0 <= d <= 200 for d in hold), hold
