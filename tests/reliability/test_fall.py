"""A sideways push tips the crawling sim robot (either engine): the daemon must fault "fallen" at once, hold then
relax the joints without a command storm, refuse `start` while the robot lies there, and crawl
again after bridge/sim/reset."""

import json

import numpy as np
import pytest

from crawld.robots import NAO as robot
from crawld.daemon.controller import FALL_HOLD_S, FALL_RELAX_S, Controller
from crawld.link.protocol import Sensor

from ..conftest import run_cli, wait_for
from . import CFG, Stack, fallen_sample, ms, roll_deg

# 60 N for 0.3 s tipped the crawling robot past max_roll_deg in 8 of 8 tries (max |roll| >170°)
# and it never landed back on hands and knees; 15-25 N tip it only at some phases of the gait.
PUSH = {"force": [0, 60, 0], "duration": 0.3}


@pytest.fixture(params=["sim", "mujoco"], ids=["pybullet", "mujoco"])
def stack(procs, request):
    st = Stack(procs, "fall", request.param)
    st.start_bridge()
    st.start_daemon()
    st.wait_connected()
    yield st
    st.close()


@pytest.mark.slow
def test_push_faults_fallen_within_100_ms_holds_then_relaxes_without_a_command_storm(stack):
    obs, rate = stack.obs, CFG.loop.rate_hz
    stack.start_crawling()
    n_sensors = len(obs.sensors)
    ok, rep = obs.query(obs.keys["sim_push"], json.dumps(PUSH))
    assert ok, rep
    st = wait_for(lambda: (lambda s: s if s and s["mode"] == "fault" else None)(obs.status()),
                  timeout=5, every=0.01, what="fault after the push")
    assert st["fault"] == "fallen", st
    since = st["mode_since"]

    # latency: the first sample beyond the limits (bridge stamp) → the daemon's mode change
    beyond = next((s for _, s in obs.sensors[n_sensors:] if fallen_sample(s)), None)
    assert beyond is not None, "the daemon faulted but no sample we saw was beyond the limits"
    latency = since - beyond.stamp_ns / 1e9
    first_state = wait_for(lambda: next((t for t, s in list(obs.states) if s["mode"] == "fault"),
                                        None), what="a state publication with the fault")
    print(f"\nfall: first sample beyond the limits (roll {roll_deg(beyond):.1f}°) → mode fault "
          f"{ms(latency)} ms; first state publication with the fault "
          f"{ms(first_state - beyond.stamp_ns / 1e9)} ms after that sample")
    assert 0 <= latency <= 0.100

    # held FALL_HOLD_S, then relaxed to 0 over FALL_RELAX_S: read back from the robot itself
    relaxed = wait_for(lambda: next((s for _, s in obs.sensors[n_sensors:]
                                     if s.stamp_ns / 1e9 > since and np.all(s.stiffness < 1e-3)),
                                    None), timeout=FALL_HOLD_S + FALL_RELAX_S + 5,
                       what="stiffness 0 on the robot")
    t_relaxed = relaxed.stamp_ns / 1e9 - since
    print(f"fall: robot stiffness 0 after {ms(t_relaxed)} ms "
          f"(hold {FALL_HOLD_S} s + ramp {FALL_RELAX_S} s)")
    assert FALL_HOLD_S + 0.5 * FALL_RELAX_S < t_relaxed < FALL_HOLD_S + FALL_RELAX_S + 0.5

    # the commands of the fault: one per tick, the same joint targets throughout, full
    # stiffness while holding, none at the end
    window = 2.0
    wait_for(lambda: obs.commands[-1][1].stamp_ns / 1e9 > since + window, what="2 s of commands")
    fault_cmds = [c for _, c in obs.commands if since <= c.stamp_ns / 1e9 < since + window]
    n = len(fault_cmds)
    print(f"fall: {n} commands in the {window:g} s after the fault ({n / window:.0f}/s at "
          f"{rate:g} Hz)")
    assert 0.8 * rate * window <= n <= rate * window + 2
    # one command per tick, each once, in order: the daemon numbers what it publishes, so a
    # gap is a sample the observer lost (control traffic drops on congestion, by design), never
    # a second command for a tick
    gaps = np.diff([c.seq for c in fault_cmds])
    assert np.all(gaps >= 1) and np.sum(gaps - 1) <= 0.2 * rate * window, gaps
    for c in fault_cmds:
        np.testing.assert_array_equal(c.q, fault_cmds[0].q)
    held = [c for c in fault_cmds if c.stamp_ns / 1e9 < since + FALL_HOLD_S - 0.02]
    assert held and all(np.all(c.stiffness == 1.0) for c in held)
    assert np.all(fault_cmds[-1].stiffness == 0.0)


@pytest.mark.slow
def test_start_is_refused_while_fallen_and_accepted_after_sim_reset_then_it_crawls(stack):
    obs = stack.obs
    stack.start_crawling()
    ok, rep = obs.query(obs.keys["sim_push"], json.dumps(PUSH))
    assert ok, rep
    wait_for(lambda: (obs.status() or {}).get("fault") == "fallen", timeout=5, every=0.02,
             what="fallen")
    r = run_cli("ctl", "--robot", stack.robot, "--connect", stack.d_ep, "start")
    print(f"\nctl start while fallen: exit {r.returncode}: {r.stderr.strip()}")
    assert r.returncode == 1
    assert "fallen" in r.stderr and "not back in posture" in r.stderr
    assert obs.status()["mode"] == "fault"

    ok, rep = obs.query(obs.keys["sim_reset"], timeout=10)
    assert ok, rep
    # the daemon takes the reset robot as a new one (fault no longer "fallen"), holding it
    wait_for(lambda: (lambda s: s and s["fault"] != "fallen" and s["bridge"]["connected"])(
        obs.status()), timeout=10, every=0.02, what="the reset robot adopted")
    r = run_cli("ctl", "--robot", stack.robot, "--connect", stack.d_ep, "start")
    assert r.returncode == 0, r.stderr
    stack.wait_mode("crawling")
    stack.wait_cpg_moving()
    assert abs(roll_deg(obs.sensors[-1][1])) < CFG.safety.max_roll_deg / 2


def _sample(t: float, stiffness: float, on_side: bool = False) -> Sensor:
    n = 26
    angles = [np.pi / 2, 0.0, 0.0] if on_side else [0.0, 0.9, 0.0]  # lateral tilt 90° / 0°
    return Sensor(seq=0, stamp_ns=0, sim_time=t, ack=0, q=robot.crawl(), dq=np.zeros(n),
                  stiffness=np.full(n, stiffness), imu_angle=np.array(angles),
                  gyro=np.zeros(3), acc=np.zeros(3))


def test_robot_time_going_backwards_makes_a_relaxed_fallen_daemon_hold_the_new_robot():
    c, dt = Controller(CFG), 1.0 / CFG.loop.rate_hz
    c.update(_sample(1.0, 1.0), dt)
    c.command("mode", "start")
    c.update(_sample(1.01, 1.0, on_side=True), dt)
    assert (c.mode, c.fault) == ("fault", "fallen")
    t = 1.02
    while t < 1.02 + FALL_HOLD_S + FALL_RELAX_S + 0.1:
        _, stiff = c.update(_sample(t, 0.0, on_side=True), dt)
        t += dt
    assert np.all(stiff == 0)
    q, stiff = c.update(_sample(0.0, 1.0), dt)  # sim reset: new world, time from 0, stiff
    assert (c.mode, c.fault) == ("fault", "robot restarted")
    assert np.all(stiff == 1.0)  # held as reported, not dropped
    np.testing.assert_allclose(q, robot.crawl())
    c.command("mode", "start")
    assert c.mode == "posture"
