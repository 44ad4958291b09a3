"""The protection through NAOqi, over real processes: a virtual NAOqi (real libqi) whose shoulder
holds a load while stiff and heats by the sim's heat model (crawld/core/thermal.py) ←
`crawld bridge naoqi`, which reads every joint's temperature, status and current in one batched
ALMemory.getListData off the command path ← `crawld run --bridge naoqi` (real zenoh) ←
`crawld ctl start`. The kinematic virtual NAO, not the PyBullet one: on this 2-core box the
physics NAOqi answers too slowly for a 25 Hz bridge. Functional deadlines only."""

import json
import time

import pytest
import qi

from bridges.naoqi import virtual_client as vn
from crawld.config import Config
from crawld.link.zsession import free_port, open_session
from crawld.robots import NAO as robot

from .conftest import endpoint, run_cli, wait_for

qi.logging.setFilters("-qi.path.sdklayout")
pytestmark = pytest.mark.slow
HOT = "LShoulderPitch"  # the crawl loads the shoulders most (docs/reliability.md "Protection")
TAU_S = 20.0  # a short heating (and cooling) time constant: the same states, sooner
# 1.1 × the shoulder's rated torque: its steady state (25 °C + 54 K at full stiffness) is above
# the robot's own hot threshold (sim.status_c[0], 75 °C): a crawl that went on would make the
# robot cut the joint
LOAD = 1.1


def status_of(z, robot_name):
    for r in z.get(f"crawl/{robot_name}/status", timeout=2.0):
        if r.ok is not None:
            return json.loads(r.ok.payload.to_string())
    return None


def test_a_hot_shoulder_through_naoqi_slows_then_lies_down_refuses_start_until_cool(procs):
    cfg = Config()
    robot_name = f"hot{free_port()}"
    nao = vn.Process(free_port(), "2.8.6.23", sets=[f"sim.thermal_tau_s={TAU_S}"],
                     loads=[f"{HOT}={LOAD}"]).start(timeout=60)
    inspect = vn.Inspector(nao.url)
    ep_bridge, ep_daemon = endpoint(), endpoint()
    # a loaded 2-core box, a physics NAOqi: slow answers must not fault or disconnect it
    sets = ["--set", "daemon.bridge_timeout_ms=3000", "--set", "naoqi.call_timeout_ms=3000",
            "--set", "naoqi.rate_hz=25"]
    bridge = procs("bridge", "naoqi", "--url", nao.url, "--robot", robot_name,
                   "--listen", ep_bridge, "--connect", ep_daemon, *sets)
    procs("run", "--bridge", "naoqi", "--robot", robot_name, "--listen", ep_daemon,
          "--connect", ep_bridge, *sets)
    z = open_session([], [ep_daemon, ep_bridge])
    ctl = ("ctl", "--robot", robot_name, "--connect", ep_daemon)
    t0, seen = time.monotonic(), []

    def status():
        st = status_of(z, robot_name)
        if st and (not seen or seen[-1][1:] != (st["mode"], st["protect"]["state"])):
            seen.append((round(time.monotonic() - t0, 1), st["mode"], st["protect"]["state"]))
        return st

    try:
        # the bridge's health read reaches the daemon: the hot joint is known, not invented
        wait_for(lambda: (st := status()) and st["bridge"]["connected"]
                 and st["temperature_c"]["max"] is not None, timeout=60, every=0.2,
                 what="the daemon sees the joints' temperatures through NAOqi")
        r = run_cli(*ctl, "start", timeout=30)
        assert r.returncode == 0, r.stdout + r.stderr
        wait_for(lambda: (st := status()) and st["mode"] == "crawling", timeout=60, every=0.2,
                 what="crawling")
        # the shoulder 2 °C below protect.slow_c as the crawl begins (sim.joint_temp_c is the
        # virtual robot's start, and a limp joint cools until the daemon is up and stands)
        inspect.set_temperature({HOT: cfg.protect.slow_c - 2})
        wait_for(lambda: (st := status()) and st["temperature_c"]["joint"] == HOT, timeout=30,
                 every=0.1, what="the hot shoulder seen")
        wait_for(lambda: (st := status()) and st["protect"]["state"] == "slow", timeout=120,
                 every=0.2, what="protection slow")
        assert ("crawling", "slow") in [(m, p) for _, m, p in seen]  # slower, still crawling
        wait_for(lambda: (st := status()) and st["mode"] == "fault", timeout=240, every=0.2,
                 what="the controlled rest, then the fault")
        st = status()
        assert HOT in st["fault"], st["fault"]
        assert "resting" in [m for _, m, _ in seen]  # lay down first, then the fault
        peak = st["protect"]["peak_temperature_c"]
        print(f"\ntimeline (s, mode, protection): {seen}; peak °C {peak}")
        assert max(peak.values()) < cfg.sim.status_c[0]  # never hot by the robot's own measure
        assert st["protect"]["refused"] == 0

        r = run_cli(*ctl, "start", timeout=30)
        assert r.returncode == 1 and HOT in r.stdout + r.stderr, r.stdout + r.stderr
        wait_for(lambda: (st := status()) and st["temperature_c"]["max"] is not None
                 and st["temperature_c"]["max"] < cfg.protect.resume_c, timeout=240, every=0.5,
                 what=f"every joint below protect.resume_c {cfg.protect.resume_c}")
        r = run_cli(*ctl, "start", timeout=30)
        assert r.returncode == 0, r.stdout + r.stderr
        wait_for(lambda: (st := status()) and st["mode"] == "crawling", timeout=60, every=0.2,
                 what="crawling again")
        health = json.loads(next(iter(z.get(f"crawl/{robot_name}/bridge/status", timeout=2.0)))
                            .ok.payload.to_string())["health"]
        print(f"timeline {seen}; bridge health read {health}")
        assert health["reads"] > 0 and health["errors"] == 0
    finally:
        z.close()
        bridge.stop()
        inspect.close()
        nao.stop()
