"""`crawld bridge naoqi` as a real process against the virtual NAOqi over real libqi, commanded
over real zenoh by this test: safe start, streaming rate, watchdog, refusal of bad input,
reconnection, safe stop. Timings are printed (pytest -s) and asserted only generously."""

import json
import math
import threading
import time

import numpy as np
import pytest
import qi

from bridges.naoqi import virtual_client as vn
from crawld.robots import NAO as robot
from crawld.link import protocol
from crawld.link.zsession import free_port, open_session

from .conftest import endpoint, wait_for

qi.logging.setFilters("-qi.path.sdklayout")
LSP, LHP = robot.index["LShoulderPitch"], robot.index["LHipPitch"]


def oscillation(t: float) -> np.ndarray:
    q = robot.crawl()
    q[LSP] += 0.15 * math.sin(2 * math.pi * t)
    q[LHP] += 0.25 * math.sin(2 * math.pi * t)
    return q


class Stack:
    """Virtual NAOqi process + bridge process + this test's zenoh session toward the bridge."""

    def __init__(self, procs, version: str, sets: tuple[str, ...]):
        self.robot = f"nt{free_port()}"
        self.nao = vn.Process(free_port(), version).start()
        self.inspect = vn.Inspector(self.nao.url)
        ep = endpoint()
        self.bridge = procs("bridge", "naoqi", "--url", self.nao.url, "--robot", self.robot,
                            "--listen", ep, "--connect", endpoint(),
                            *[a for s in sets for a in ("--set", s)])
        self.z = open_session([], [ep])
        self.keys = protocol.keys(self.robot)
        self.pub = self.z.declare_publisher(self.keys["command"])
        self.seq = 0
        self.last_put = 0.0
        self._run = threading.Event()
        self._thread = None

    def status(self) -> dict | None:
        for r in self.z.get(self.keys["status"], timeout=1.0):
            if r.ok is not None:
                return json.loads(r.ok.payload.to_string())
        return None

    def wait_status(self, cond, timeout=15.0, what="bridge status"):
        return wait_for(lambda: (st := self.status()) is not None and cond(st) and st,
                        timeout=timeout, every=0.05, what=what)

    def put(self, q, stiffness=1.0, raw: bytes | None = None) -> None:
        self.seq += 1
        self.pub.put(raw if raw is not None else protocol.encode_command(protocol.Command(
            seq=self.seq, stamp_ns=time.monotonic_ns(), ack=0, q=q,
            stiffness=np.full(robot.n_joints, stiffness))))
        self.last_put = time.monotonic()

    def stream(self, q_of_t=oscillation, hz=100.0) -> None:
        """Publish commands at hz from a thread until stop_stream() (a daemon's rhythm)."""
        self._run.set()

        def loop():
            t0 = time.monotonic()
            while self._run.is_set():
                self.put(q_of_t(time.monotonic() - t0))
                time.sleep(1.0 / hz)

        self._thread = threading.Thread(target=loop, daemon=True)
        self._thread.start()

    def stop_stream(self) -> float:
        self._run.clear()
        self._thread.join()
        return self.last_put

    def close(self) -> None:
        if self._thread is not None and self._run.is_set():
            self.stop_stream()
        self.z.close()
        self.bridge.stop()
        self.inspect.close()
        self.nao.stop()


@pytest.fixture
def stack(procs):
    made = []

    def make(version="2.8.6.23", *sets) -> Stack:
        s = Stack(procs, version, ("naoqi.stiffness_ramp_s=0.5", "naoqi.start_interp_s=0.5",
                                   "bridge.relax_after_s=0.5", "bridge.relax_ramp_s=0.3",
                                   *sets))
        made.append(s)
        return s

    yield make
    for s in made:
        s.close()


def times(calls):
    return [c[1] for c in calls]


def rate_over(calls, t_from, t_to):
    return sum(t_from <= c[1] < t_to for c in calls) / (t_to - t_from)


def test_almotion_bridge_ramps_stiffness_first_then_streams_then_holds_and_relaxes(stack):
    s = stack("2.8.6.23")
    st = s.wait_status(lambda st: st["connected"], what="connected")
    assert (st["backend"], st["naoqi_version"], st["phase"]) == ("almotion", "2.8.6.23", "idle")
    q_start = np.array(s.inspect.state()["q"])
    s.stream()
    s.wait_status(lambda st: st["phase"] == "track", what="tracking")
    wait_for(lambda: len(s.inspect.calls("setAngles")) > 150, timeout=20, what="150 setAngles")
    t_last = s.stop_stream()
    wait_for(lambda: max(s.inspect.state()["stiffness"]) == 0.0, what="stiffness 0")

    stiff, angles = s.inspect.calls("setStiffnesses"), s.inspect.calls("setAngles")
    first_stiff = next(c for c in stiff if max(c[3]["values"]) > 0)
    assert first_stiff[1] < angles[0][1]  # stiffness before any motion
    assert first_stiff[3]["names"] == angles[0][3]["names"] == list(robot.names)
    full = next(c for c in stiff if min(c[3]["values"]) == 1.0)
    print(f"\nstiffness ramp 0→1 took {full[1] - first_stiff[1]:.3f} s (configured 0.5 s)")
    assert full[1] - first_stiff[1] > 0.3 and full[1] <= angles[0][1]
    np.testing.assert_allclose(angles[0][3]["angles"], q_start, atol=0.02)  # from measured

    tracked = [c for c in angles if c[1] < t_last]
    rate = rate_over(tracked, tracked[-1][1] - 1.5, tracked[-1][1])
    shoulder = np.array([c[3]["angles"][LSP] for c in tracked[-75:]])
    print(f"setAngles while tracking: {rate:.1f}/s, LShoulderPitch p2p {np.ptp(shoulder):.3f} rad")
    assert rate >= 25 and np.ptp(shoulder) > 0.2  # half the 50 Hz stream, as below

    after = [c for c in angles if c[1] > t_last]
    hold = after[-1]
    print(f"last target change {1000 * (hold[1] - t_last):.0f} ms after the last command "
          f"(watchdog 100 ms); {len(after)} setAngles after it")
    assert hold[1] - t_last < 1.0  # the last command(s) still in flight, then the hold
    np.testing.assert_allclose(hold[3]["angles"], s.inspect.state()["q"], atol=0.02)
    zero = next(c for c in stiff if c[1] > t_last and max(c[3]["values"]) == 0.0)
    assert zero[1] - hold[1] > 0.5  # nothing sent to the joints while holding and relaxing
    print(f"stiffness 0 at {zero[1] - t_last:.3f} s after the last command "
          f"(watchdog 0.1 + relax_after 0.5 + ramp 0.3 = 0.9 s)")
    assert 0.6 <= zero[1] - t_last < 0.9 + 1.0
    counts = s.inspect.state()["counts"]
    assert "setFallManagerEnabled" not in counts and "setState" not in counts  # not configured
    assert s.bridge.p.poll() is None


def test_dcm_bridge_sends_timed_aliases_ahead_of_the_dcm_clock(stack):
    s = stack("2.1.4.13", "naoqi.dcm_delay_ms=100")
    s.wait_status(lambda st: st["connected"] and st["backend"] == "dcm", what="dcm backend")
    q_start = np.array(s.inspect.state()["q"])
    s.stream()
    s.wait_status(lambda st: st["phase"] == "track", what="tracking")
    wait_for(lambda: len(s.inspect.calls("setAlias")) > 200, timeout=20, what="200 setAlias")
    s.stop_stream()

    aliases = {c[3]["name"]: c[3]["keys"] for c in s.inspect.calls("createAlias")}
    assert len(s.inspect.calls("createAlias")) == 2
    assert aliases["crawld_position"][0] == "Device/SubDeviceList/HeadYaw/Position/Actuator/Value"
    assert len(aliases["crawld_position"]) == robot.n_joints - 1  # no RHipYawPitch actuator
    sets = s.inspect.calls("setAlias")
    ahead = np.array([c[3]["times"][0] - c[3]["now"] for c in sets])
    print(f"\nsetAlias time ahead of the DCM clock on arrival: min {ahead.min()} ms, "
          f"median {np.median(ahead):.0f} ms, max {ahead.max()} ms (dcm_delay_ms 100)")
    assert 50 < np.median(ahead) <= 101  # a CPU stall may delay a few; the plan is 100 ahead
    assert all(c[3]["update"] == "ClearAfter" for c in sets)
    pos = [c for c in sets if c[3]["name"] == "crawld_position"]
    hard = [c for c in sets if c[3]["name"] == "crawld_hardness"]
    first_hard = next(c for c in hard if max(v[0] for v in c[3]["values"]) > 0)
    assert pos[0][0] < first_hard[0]  # actuators pinned to the sensors before stiffness rises
    np.testing.assert_allclose([v[0] for v in pos[0][3]["values"]],
                               np.delete(q_start, robot.index["RHipYawPitch"]), atol=0.02)
    moving = [c for c in pos if c[0] > first_hard[0]]
    # streamed at the bridge's 50 Hz: at least half of it on a loaded 2-core box (36 Hz was seen
    # in CI); one that stopped streaming or sent only on change would be far below
    assert moving and rate_over(moving, moving[-1][1] - 1.5, moving[-1][1]) >= 25


def test_malformed_commands_are_refused_counted_and_move_nothing(stack):
    s = stack("2.8.6.23")
    s.wait_status(lambda st: st["connected"], what="connected")
    before = s.inspect.state()
    good = protocol.encode_command(protocol.Command(
        seq=1, stamp_ns=1, ack=0, q=robot.crawl() + 0.5, stiffness=np.ones(robot.n_joints)))
    nan = protocol.encode_command(protocol.Command(
        seq=2, stamp_ns=1, ack=0, q=np.full(robot.n_joints, np.nan),
        stiffness=np.ones(robot.n_joints)))
    too_stiff = good.replace(np.float32(1.0).tobytes(), np.float32(2.0).tobytes())
    bad = [b"garbage", good[:-4], good + b"\0", good[:3] + bytes([9]) + good[4:], nan, too_stiff]
    for raw in bad:
        s.put(None, raw=raw)
    st = s.wait_status(lambda st: st["commands_refused"] == len(bad), what="all refused")
    assert st["commands_received"] == 0 and "command refused" in st["last_error"]
    wait_for(lambda: s.status()["sensor_seq"] > st["sensor_seq"] + 10, what="10 more ticks")
    after = s.inspect.state()
    assert "setAngles" not in after["counts"] and "setStiffnesses" not in after["counts"]
    assert after["q"] == before["q"] and after["stiffness"] == before["stiffness"]
    assert s.status()["phase"] == "idle"


def test_naoqi_lost_is_reported_and_the_bridge_reconnects_by_itself(stack):
    s = stack("2.8.6.23", "naoqi.user='nao'", "naoqi.password='nao'")
    s.wait_status(lambda st: st["connected"], what="connected")
    s.inspect.close()
    s.nao.stop(sig=9)  # NAOqi crashes
    t_lost = time.monotonic()
    st = s.wait_status(lambda st: not st["connected"], what="disconnected")
    print(f"\ndisconnected reported {time.monotonic() - t_lost:.2f} s after NAOqi died: "
          f"{st['last_error']}")
    assert "NAOqi" in st["last_error"] and s.bridge.p.poll() is None
    seq = st["sensor_seq"]
    s.nao.start()
    s.inspect = vn.Inspector(s.nao.url)
    t_back = time.monotonic()
    st = s.wait_status(lambda st: st["connected"] and st["sensor_seq"] > seq, timeout=15,
                       what="reconnected")
    print(f"reconnected {time.monotonic() - t_back:.2f} s after NAOqi came back "
          f"(backoff 0.5 s doubling to 5 s); counters {st['counters']}")
    assert st["counters"]["connects"] == 2 and st["counters"]["disconnects"] == 1


def test_sigterm_ramps_stiffness_down_then_restores_life_and_fall_manager(stack):
    s = stack("2.8.6.23", "naoqi.manage_autonomous_life=true", "naoqi.disable_fall_manager=true")
    s.wait_status(lambda st: st["connected"], what="connected")
    taken = s.inspect.state()
    assert (taken["life"], taken["fall_manager"]) == ("disabled", False)
    s.stream(lambda t: robot.crawl())
    s.wait_status(lambda st: st["phase"] == "track", what="tracking")
    t_term = time.monotonic()
    assert s.bridge.stop() == 0
    s.stop_stream()
    log = s.inspect.log()
    down = [c for c in log if c[2] == "setStiffnesses" and c[1] > t_term]
    assert len(down) > 5 and max(down[-1][3]["values"]) == 0.0
    assert all(np.diff([max(c[3]["values"]) for c in down]) <= 0)
    print(f"\nstiffness 1→0 on SIGTERM over {down[-1][1] - down[0][1]:.2f} s (configured 0.5 s)")
    restored = [c for c in log if c[2] in ("setFallManagerEnabled", "setState") and c[1] > t_term]
    assert [(c[2], c[3]) for c in restored] == [("setFallManagerEnabled", {"enable": True}),
                                                 ("setState", {"state": "solitary"})]
    assert restored[0][1] > down[-1][1]
    assert "setAngles" not in [c[2] for c in log if c[1] > down[0][1]]
