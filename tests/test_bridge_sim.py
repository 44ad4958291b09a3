"""`crawld bridge sim` (PyBullet) and `crawld bridge mujoco` as real processes behind the one bridge
protocol: round trips, garbage that moves nothing, the watchdog, reset and push; every test runs
against both engines."""

import json
import os
import time

import numpy as np
import pytest
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crawld.robots import NAO as robot
from crawld.link import protocol
from crawld.link.zsession import open_session

from .conftest import endpoint, wait_for

ROBOT = "bsim"
KEYS = protocol.keys(ROBOT)


class Peer:
    """The daemon's side of the protocol, by hand."""

    def __init__(self, ep):
        self.s = open_session([], [ep])
        self.samples: list[protocol.Sensor] = []
        self.sub = self.s.declare_subscriber(KEYS["sensors"], lambda smp: self.samples.append(
            protocol.decode_sensor(smp.payload.to_bytes(), robot.n_joints)))
        # blocking: zenoh's default drops a put on a full queue, and a flood (the fuzz below)
        # must arrive whole to be counted
        self.pub = self.s.declare_publisher(KEYS["command"],
                                            congestion_control=zenoh.CongestionControl.BLOCK)
        self.seq = 0
        self.sent = 0  # fuzz inputs put

    def command(self, q, stiffness=1.0):
        self.seq += 1
        self.pub.put(protocol.encode_command(protocol.Command(
            seq=self.seq, stamp_ns=0, ack=self.samples[-1].seq if self.samples else 0,
            q=np.asarray(q, float), stiffness=np.full(robot.n_joints, stiffness))))

    def query(self, key, payload=None, missing_ok=False):
        """(ok, reply); None for no reply when missing_ok (a bridge still working through a
        flood answers later: its zenoh callbacks queue behind the flood's). The deadline is a
        loaded box's, not a bound: a reply within it passes as soon as it comes."""
        replies = list(self.s.get(key, payload=payload, timeout=15.0))
        if missing_ok and not replies:
            return None
        assert len(replies) == 1
        r = replies[0]
        return (True, json.loads(r.ok.payload.to_string())) if r.ok is not None else (
            False, json.loads(r.err.payload.to_string()))

    def close(self):
        self.sub.undeclare()
        self.s.close()


@pytest.fixture(params=["sim", "mujoco"], ids=["pybullet", "mujoco"])
def bridge(procs, request):
    ep = endpoint()
    p = procs("bridge", request.param, "--realtime", "--robot", ROBOT, "--listen", ep,
              "--set", "bridge.relax_after_s=2", "--set", "bridge.relax_ramp_s=0.5")
    peer = Peer(ep)
    wait_for(lambda: len(peer.samples) > 5, timeout=60, what="sensor samples")
    yield p, peer
    peer.close()


def test_commands_move_the_joints_and_sensors_report_them(bridge):
    p, peer = bridge
    q = robot.crawl().copy()
    i = robot.index["HeadYaw"]
    q[i] = 0.5
    wait_for(lambda: (peer.command(q), abs(peer.samples[-1].q[i] - 0.5) < 0.05)[1],
             timeout=20, what="HeadYaw at 0.5")
    s = peer.samples[-1]
    assert s.ack == peer.seq or s.ack == peer.seq - 1 or s.ack > 0
    assert s.pose_valid and s.sim_time > 0
    ok, st = peer.query(KEYS["status"])
    assert ok and st["backend"] == "sim" and st["commands_received"] > 0
    assert st["engine"] == ("mujoco" if "mujoco" in p.args else "pybullet")


@settings(max_examples=500, deadline=None, suppress_health_check=list(HealthCheck),
          database=None)
@given(st.binary(max_size=protocol.command_size(robot.n_joints) + 8))
def _fuzz(peer, raw):
    peer.pub.put(raw)
    peer.sent += 1


def test_garbage_commands_are_counted_and_move_nothing(bridge):
    p, peer = bridge
    q0 = peer.samples[-1].q.copy()
    bad = [b"", b"CRW", protocol.encode_command(protocol.Command(
        seq=1, stamp_ns=0, ack=0, q=np.zeros(robot.n_joints),
        stiffness=np.ones(robot.n_joints)))[:-1]]
    c = protocol.Command(seq=2, stamp_ns=0, ack=0, q=np.full(robot.n_joints, np.nan),
                         stiffness=np.ones(robot.n_joints))
    bad.append(protocol.encode_command(c))
    wrong_version = bytearray(protocol.encode_command(protocol.Command(
        seq=3, stamp_ns=0, ack=0, q=np.zeros(robot.n_joints), stiffness=np.ones(robot.n_joints))))
    wrong_version[3] = 99
    bad.append(bytes(wrong_version))
    for raw in bad:
        peer.pub.put(raw)
    _fuzz(peer)
    # every input refused and counted (Hypothesis runs each distinct input once: fewer than
    # max_examples of them may be sent)
    ok, st = wait_for(lambda: (lambda r: r if r and r[1]["commands_refused"] >= 5 + peer.sent
                               else None)(peer.query(KEYS["status"], missing_ok=True)),
                      timeout=90, every=0.2, what=f"{5 + peer.sent} refusals counted")
    assert peer.sent >= 300 and st["commands_refused"] == 5 + peer.sent
    assert st["commands_received"] == 0 and p.p.poll() is None
    n = len(peer.samples)
    wait_for(lambda: len(peer.samples) > n + 10, what="more samples")
    np.testing.assert_allclose(peer.samples[-1].q, q0, atol=0.02)  # still the settled posture


def test_watchdog_holds_then_relaxes_when_commands_stop(bridge):
    _, peer = bridge
    for _ in range(20):
        peer.command(robot.crawl())
    states = []  # hold lasts relax_after_s (2 s: seen between polls on a loaded box too)
    wait_for(lambda: (states.append(peer.query(KEYS["status"])[1]["watchdog"]),
                      states[-1] == "relaxed")[1], timeout=30, every=0.05, what="relaxed")
    assert "hold" in states and states.index("hold") < len(states) - 1
    wait_for(lambda: np.all(peer.samples[-1].stiffness < 1e-6), timeout=5, what="stiffness 0")
    peer.command(robot.crawl())
    wait_for(lambda: peer.query(KEYS["status"])[1]["watchdog"] == "ok", what="ok again")


def test_push_and_reset_queries_validate_and_act(bridge):
    _, peer = bridge
    ok, err = peer.query(KEYS["sim_push"], '{"force": [1, 2], "duration": 0.1}')
    assert not ok and "push.force" in err["error"]
    ok, err = peer.query(KEYS["sim_push"], '{"force": [0, 0, 0], "duration": 99}')
    assert not ok and "push.duration" in err["error"]
    ok, err = peer.query(KEYS["sim_push"], "not json")
    assert not ok and "JSON object" in err["error"]
    y0 = peer.samples[-1].pose[1]
    ok, _ = peer.query(KEYS["sim_push"], '{"force": [0, 60, 0], "duration": 0.3}')
    assert ok
    wait_for(lambda: abs(peer.samples[-1].pose[1] - y0) > 0.02, timeout=10, what="pushed")
    ok, rep = peer.query(KEYS["sim_reset"])
    assert ok and "sim_time" in rep
    wait_for(lambda: abs(peer.samples[-1].pose[1] - y0) < 0.01, timeout=10, what="reset")


def _thread_cpu_s(pid: int, tid: int) -> float:
    """User + system CPU time of one thread, s (/proc/PID/task/TID/stat, in clock ticks)."""
    with open(f"/proc/{pid}/task/{tid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_a_realtime_sim_slower_than_real_time_still_leaves_a_quarter_of_its_core(procs):
    # five physics steps in every 1 ms period: more work than the period on any box here. The
    # loop is SCHED_FIFO: never sleeping, it would starve every other thread on its core.
    ep = endpoint()
    p = procs("bridge", "sim", "--realtime", "--robot", ROBOT, "--listen", ep,
              "--set", "sim.control_hz=1000", "--set", "sim.physics_hz=5000")
    peer = Peer(ep)
    try:
        wait_for(lambda: len(peer.samples) > 50, timeout=60, what="sensor samples")
        pid, n0, sim0 = p.p.pid, len(peer.samples), peer.samples[-1].sim_time
        c0, t0 = _thread_cpu_s(pid, pid), time.monotonic()  # the loop is the main thread
        wait_for(lambda: len(peer.samples) > n0 + 1000, timeout=60, what="1000 more samples")
        c1, t1, sim1 = _thread_cpu_s(pid, pid), time.monotonic(), peer.samples[-1].sim_time
    finally:
        peer.close()
    pace, share = (sim1 - sim0) / (t1 - t0), (c1 - c0) / (t1 - t0)
    assert pace < 0.9, f"sim time at {pace:.2f} x real time: it kept up, no premise"
    assert share <= 0.85, f"the loop thread took {share:.2f} of a core at {pace:.2f} x real time"
