"""End to end over real processes: virtual NAOqi (real libqi) ← `crawld bridge naoqi` ←
`crawld run --bridge naoqi` (real zenoh) ← `crawld ctl start`. Timings are printed (pytest -s)
and asserted only with the acceptance bounds; exact figures live in docs/naoqi.md."""

import json
import signal
import time

import numpy as np
import pytest
import qi

from bridges.naoqi import virtual_client as vn
from crawld.robots import NAO as robot
from crawld.link.zsession import free_port, open_session

from .conftest import endpoint, run_cli, wait_for

qi.logging.setFilters("-qi.path.sdklayout")
pytestmark = pytest.mark.slow
RELAX_AFTER_S, RELAX_RAMP_S = 1.0, 0.5
WATCHED = ("LShoulderPitch", "RShoulderPitch", "LHipPitch", "RHipPitch")


@pytest.fixture
def crawling(procs):
    """The whole stack, crawling. Yields a namespace of its parts; everything is stopped."""
    robot_name = f"e2e{free_port()}"
    nao = vn.Process(free_port(), "2.8.6.23").start()  # NAO V6: the almotion backend
    inspect = vn.Inspector(nao.url)
    ep_bridge, ep_daemon = endpoint(), endpoint()
    sets = ["--set", f"bridge.relax_after_s={RELAX_AFTER_S}",
            "--set", f"bridge.relax_ramp_s={RELAX_RAMP_S}",
            "--set", "daemon.bridge_timeout_ms=300"]  # a loaded 2-core box must not fault it
    bridge = procs("bridge", "naoqi", "--url", nao.url, "--robot", robot_name,
                   "--listen", ep_bridge, "--connect", ep_daemon, *sets)
    daemon = procs("run", "--bridge", "naoqi", "--robot", robot_name, "--listen", ep_daemon,
                   "--connect", ep_bridge, *sets)
    z = open_session([], [ep_daemon, ep_bridge])

    def query(key):
        for r in z.get(key, timeout=1.0):
            if r.ok is not None:
                return json.loads(r.ok.payload.to_string())
        return None

    ns = type("Stack", (), {})()
    ns.nao, ns.inspect, ns.bridge, ns.daemon = nao, inspect, bridge, daemon
    ns.status = lambda: query(f"crawl/{robot_name}/status")
    ns.bridge_status = lambda: query(f"crawl/{robot_name}/bridge/status")
    try:
        wait_for(lambda: (st := ns.status()) and st["bridge"]["connected"], timeout=30,
                 every=0.1, what="daemon sees the bridge's sensor samples")
        ctl = run_cli("ctl", "--robot", robot_name, "--connect", ep_daemon, "start", timeout=30)
        assert ctl.returncode == 0, ctl.stdout + ctl.stderr
        wait_for(lambda: (st := ns.status()) and st["mode"] == "crawling", timeout=30,
                 every=0.1, what="mode crawling")
        ns.t_crawling = time.monotonic()
        yield ns
    finally:
        z.close()
        daemon.stop()
        bridge.stop()
        inspect.close()
        nao.stop()


def crawl_calls(s, after_s):
    """setAngles received after after_s seconds of crawling."""
    return [c for c in s.inspect.calls("setAngles") if c[1] > s.t_crawling + after_s]


def joint(calls, name):
    return np.array([c[3]["angles"][robot.index[name]] for c in calls])


def test_daemon_crawls_the_virtual_nao_through_the_naoqi_bridge(crawling):
    s = crawling
    # 2 s for the CPG to engage and the speed to ramp up to 1, then 200 commands (4 s at
    # 50 Hz: about 3 crawl periods)
    wait_for(lambda: len(crawl_calls(s, 2.0)) >= 200, timeout=25, every=0.1,
             what="200 setAngles while crawling")
    st = s.status()
    assert st["mode"] == "crawling" and st["fault"] == "" and st["bridge"]["connected"]
    assert st["bridge"]["age_ms"] < 300  # sensor samples keep arriving at the daemon

    log = s.inspect.log()
    stiff = [c for c in log if c[2] == "setStiffnesses" and max(c[3]["values"]) > 0]
    angles = [c for c in log if c[2] == "setAngles"]
    assert stiff and angles and stiff[0][1] < angles[0][1]  # stiffness before any motion
    window = [c for c in angles if c[1] > s.t_crawling + 2.0]
    assert angles == sorted(angles, key=lambda c: c[0])
    rate = len(window) / (window[-1][1] - window[0][1])
    swing = {n: round(float(np.ptp(joint(window, n))), 3) for n in WATCHED}
    # an oscillation, not a drift: it crosses its mean repeatedly
    crossings = {n: int(np.count_nonzero(np.diff(np.sign(x - x.mean()))))
                 for n in WATCHED for x in [joint(window, n)]}
    print(f"\nsetAngles while crawling: {rate:.1f}/s over {len(window)} calls; "
          f"peak-to-peak {swing}; mean crossings {crossings}")
    assert rate >= 40
    assert swing["LShoulderPitch"] > 0.15 and swing["RShoulderPitch"] > 0.15
    assert swing["LHipPitch"] > 0.25 and swing["RHipPitch"] > 0.25
    assert min(crossings.values()) >= 4
    # the virtual joints follow: measured angles come back through the bridge
    q = np.array(s.inspect.state()["q"])
    assert np.abs(q - np.array(window[-1][3]["angles"])).max() < 0.3


def test_daemon_sigkill_freezes_targets_then_relaxes_while_the_bridge_keeps_running(crawling):
    s = crawling
    wait_for(lambda: len(crawl_calls(s, 1.0)) >= 50, timeout=20, every=0.1,
             what="50 setAngles while crawling")
    s.daemon.p.send_signal(signal.SIGKILL)
    t_kill = time.monotonic()
    s.daemon.p.wait(5)
    wait_for(lambda: max(s.inspect.state()["stiffness"]) == 0.0,
             timeout=RELAX_AFTER_S + 3.0, every=0.02, what="stiffness 0")

    log = [c for c in s.inspect.log() if c[1] > t_kill - 0.5]
    angles = [c for c in log if c[2] == "setAngles"]
    changes = [b[1] for a, b in zip(angles, angles[1:]) if b[3]["angles"] != a[3]["angles"]]
    frozen = max(changes) - t_kill
    zero = next(c[1] for c in log if c[2] == "setStiffnesses" and c[1] > t_kill
                and max(c[3]["values"]) == 0.0) - t_kill
    last_call = angles[-1][1] - t_kill  # the hold: measured angles, once
    print(f"\nSIGKILL → last joint target change after {1000 * frozen:.0f} ms, last setAngles "
          f"(hold) after {1000 * last_call:.0f} ms; stiffness 0 after {zero:.3f} s "
          f"(watchdog 0.1 + relax_after_s {RELAX_AFTER_S} + ramp {RELAX_RAMP_S})")
    assert frozen <= last_call < 0.3  # nothing at all is sent to the joints after 300 ms
    assert zero <= RELAX_AFTER_S + 1.0
    assert s.bridge.p.poll() is None
    st = s.bridge_status()
    assert st["connected"] and st["watchdog"] == "relaxed" and st["phase"] == "relaxed"
