"""`crawld bridge lola` against a virtual LoLA on a real Unix socket (`crawld virtual-lola`), with
the daemon and ctl as real processes: 83 Hz frames become samples and every frame is answered;
the stiffness ramps up before the first motion; daemon loss holds then relaxes; malformed and
short frames are counted and never acted on; a lost socket reconnects; SIGTERM ramps the
stiffness to 0 while still answering."""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest

from bridges.lola import bridge as lola
from crawld.robots import NAO as robot
from crawld.link import protocol
from crawld.config import Config
from crawld.daemon.service import daemon_keys
from crawld.link.zsession import open_session, query_json

from .conftest import endpoint, run_cli, wait_for

CFG = Config()
ROBOT = "v6"
I_SP = lola.JOINTS.index("LShoulderPitch")


class Lola:
    def __init__(self, procs, tmp_path, *virtual_flags: str, bridge_flags=()):
        self.sock, self.rec = str(tmp_path / "robocup"), tmp_path / "received.jsonl"
        self.d_ep, self.b_ep = endpoint(), endpoint()
        self.procs = procs
        self.start_virtual(*virtual_flags)
        self.bridge = procs("bridge", "lola", "--socket", self.sock, "--robot", ROBOT,
                            "--listen", self.b_ep, "--connect", self.d_ep,
                            "--set", "bridge.relax_after_s=0.5", "--set", "bridge.relax_ramp_s=0.5",
                            # a loaded 2-core box starves the virtual LoLA past 100 ms at times
                            "--set", "lola.frame_timeout_ms=300",
                            *bridge_flags)
        self.daemon = self.start_daemon()
        self.s = open_session([], [self.b_ep, self.d_ep])

    def start_virtual(self, *flags: str):
        self.virtual = self.procs("virtual-lola", "--socket", self.sock, "--record", str(self.rec),
                                  *flags)
        return self.virtual

    def start_daemon(self):
        return self.procs("run", "--bridge", "lola", "--robot", ROBOT, "--listen", self.d_ep,
                          "--connect", self.b_ep, "--set", "daemon.bridge_timeout_ms=1000")

    def bridge_status(self) -> dict:
        r = query_json(self.s, protocol.keys(ROBOT)["status"], None, 2.0)
        return r[1] if r else {}

    def daemon_status(self) -> dict:
        r = query_json(self.s, daemon_keys(ROBOT)["status"], None, 2.0)
        return r[1] if r else {}

    def counters(self) -> dict:
        return self.bridge_status().get("counters", {})

    def replies(self) -> list[dict]:
        if not self.rec.exists():
            return []
        lines = self.rec.read_text().splitlines()
        return [json.loads(x) for x in lines[:-1]] + (  # the last line may be half-written
            [json.loads(lines[-1])] if lines and lines[-1].endswith("}") else [])

    def ctl(self, *args):
        return run_cli("ctl", "--robot", ROBOT, "--connect", self.d_ep, *args)

    def close(self):
        self.s.close()


@pytest.fixture
def v6(procs, tmp_path, request):
    st = Lola(procs, tmp_path, *getattr(request, "param", ()))
    yield st
    st.close()


def test_frames_map_to_body_order_and_back():
    from bridges.lola.virtual import sensor_map

    q = np.arange(len(lola.JOINTS), dtype=float) / 100
    got = lola.parse_frame(sensor_map(q, np.full(len(lola.JOINTS), 0.5)), 0.3)
    for i, name in enumerate(lola.JOINTS):
        assert got["q"][robot.index[name]] == pytest.approx(q[i])
    assert got["q"][robot.index["RHipYawPitch"]] == got["q"][robot.index["LHipYawPitch"]]
    back = __import__("msgpack").unpackb(lola.command_frame(got["q"], got["stiffness"]))
    assert back["Position"] == pytest.approx(list(q)) and len(back["Stiffness"]) == 25
    bad = sensor_map(q, np.zeros(25))
    bad["Gyroscope"] = [0.0, float("nan"), 0.0]
    with pytest.raises(lola.FrameError, match="Gyroscope"):
        lola.parse_frame(bad, 0.3)


def test_every_83_hz_frame_is_answered_and_start_ramps_stiffness_before_moving(v6):
    assert v6.ctl("--wait", "60", "start").returncode == 0
    wait_for(lambda: v6.ctl("status", "--json").stdout.count('"mode": "crawling"'), timeout=30,
             every=0.2, what="crawling")
    # the CPG moves the shoulder: commands reach the virtual robot through LoLA replies
    wait_for(lambda: np.ptp([r["Position"][I_SP] for r in v6.replies()[-200:]]) > 0.05,
             timeout=30, every=0.2, what="the shoulder swinging")
    c = v6.counters()
    # each frame answered (the status may catch the loop between a frame and its reply)
    assert c["frames"] >= 100 and c["frames"] - c["replies"] in (0, 1)
    # every frame's sample reaches the daemon: over 250 frames (3 s at 83 Hz) the daemon takes
    # as many samples as the bridge read frames (one may be on its way at either end)
    n0, f0, t0 = v6.daemon_status()["bridge"]["samples"], c["frames"], time.monotonic()
    f1 = wait_for(lambda: (lambda f: f if f >= f0 + 250 else None)(v6.counters()["frames"]),
                  timeout=30, every=0.1, what="250 more frames")
    n1, t1 = v6.daemon_status()["bridge"]["samples"], time.monotonic()
    print(f"samples at the daemon: {n1 - n0} for {f1 - f0} frames, {(f1 - f0) / (t1 - t0):.1f} Hz")
    assert n1 - n0 >= f1 - f0 - 2
    rs = v6.replies()
    stiff = np.array([max(r["Stiffness"]) for r in rs])
    t = np.array([r["t"] for r in rs])
    first = int(np.argmax(stiff > 0))
    # rising no faster than 1 per stiffness_ramp_s of the robot's time (two frames of slack for
    # the reply that carries the first step), positions held at the measured posture
    ramp = slice(first, first + int(CFG.lola.stiffness_ramp_s / lola.FRAME_S))
    assert np.all(stiff[ramp] <= (t[ramp] - t[first]) / CFG.lola.stiffness_ramp_s
                  + 2 * lola.FRAME_S / CFG.lola.stiffness_ramp_s)
    held = [r["Position"][I_SP] for r in rs[first:first + 20]]
    assert np.ptp(held) < 1e-6
    assert held[0] == pytest.approx(robot.crawl()[robot.index["LShoulderPitch"]], abs=1e-4)

    # SIGTERM: stiffness to 0 over the ramp, frames still answered, exit 0
    v6.bridge.p.send_signal(signal.SIGTERM)
    assert v6.bridge.p.wait(timeout=30) == 0
    # the virtual LoLA records the bridge's last replies as it reads them
    wait_for(lambda: max(v6.replies()[-1]["Stiffness"]) == 0.0, timeout=5, every=0.05,
             what="the last reply, limp")
    tail = [max(r["Stiffness"]) for r in v6.replies()[-int(0.5 / lola.FRAME_S):]]
    assert tail[0] > 0.0 and np.all(np.diff(tail) <= 1e-9)  # ramped down, not dropped


def test_daemon_loss_holds_the_joints_then_relaxes_them(v6):
    assert v6.ctl("--wait", "60", "start").returncode == 0
    # fully ramped up (the same 0.999 that marks the ramp down below), else a kill mid-ramp-up
    # reads as a relax starting at once
    wait_for(lambda: len(v6.replies()) and min(v6.replies()[-1]["Stiffness"]) >= 0.999,
             timeout=30, every=0.2, what="full stiffness")
    t_kill = time.monotonic()  # CLOCK_MONOTONIC: the virtual LoLA's record uses the same clock
    v6.daemon.stop(signal.SIGKILL)
    n0 = len(v6.replies())
    wait_for(lambda: max(v6.replies()[-1]["Stiffness"]) == 0.0, timeout=10, every=0.1,
             what="relaxed after the daemon died")
    after = v6.replies()[n0:]
    # limp within the configured relax time: the hold starts when the daemon's token goes (at
    # the latest when the watchdog expires), relax_after_s later (0.5 s here) the stiffness ramps
    # to 0 over relax_ramp_s (0.5 s); two frames' slack for the virtual LoLA's record
    soft = next(r["t"] for r in after if max(r["Stiffness"]) < 0.999) - t_kill
    limp = next(r["t"] for r in after if max(r["Stiffness"]) == 0.0) - t_kill
    print(f"kill -> stiffness 0: {limp * 1000:.0f} ms, ramp down from {soft * 1000:.0f} ms")
    slack = 2 * lola.FRAME_S
    assert soft <= CFG.bridge.watchdog_ms / 1000 + 0.5 + slack
    assert limp - soft <= 0.5 + slack
    # no new motion after the hold: the positions stay where the watchdog held them
    hold = [r["Position"] for r in after if max(r["Stiffness"]) > 0]
    assert hold and np.ptp(np.array(hold[len(hold) // 2:]), axis=0).max() < 1e-6
    assert v6.bridge_status()["watchdog"] == "relaxed"


@pytest.mark.parametrize("v6", [("--short-at", "40", "--garbage-at", "120", "--drop-at", "250")],
                         indirect=True)
def test_bad_frames_are_refused_and_a_lost_socket_reconnects(v6):
    wait_for(lambda: v6.counters().get("connects", 0) >= 3, timeout=30, every=0.2,
             what="reconnected after the garbage and the drop")
    c = v6.counters()
    assert c["frames_refused"] >= 2  # the short map and the garbage
    assert c["disconnects"] >= 2
    # the refused ones never answered, never published (the status may catch the loop between
    # a frame and its reply)
    assert c["frames"] - c["replies"] in (0, 1)
    wait_for(lambda: v6.counters().get("frames", 0) > c["frames"] + 50, timeout=10,
             what="frames flowing again")
    st = v6.bridge_status()
    assert st["connected"] is True and st["bridge"] == "lola"


def _swinging(rs) -> bool:
    return len(rs) > 100 and np.ptp([r["Position"][I_SP] for r in rs[-150:]]) > 0.05


def test_lola_gone_and_back_faults_backs_off_reconnects_and_crawls_again(v6):
    assert v6.ctl("--wait", "60", "start").returncode == 0
    wait_for(lambda: _swinging(v6.replies()), timeout=30, every=0.2, what="crawling")
    v6.virtual.stop()  # LoLA gone: its socket closed and removed
    st = wait_for(lambda: (lambda s: s if s.get("connected") is False else None)(
        v6.bridge_status()), timeout=5, every=0.05, what="the bridge to see LoLA gone")
    assert "LoLA" in st["last_error"] and st["reconnect_in_s"] is not None
    # no LoLA to connect to: attempts back off (0.5 s, then 1 s); the daemon faults on the
    # silence past its bridge_timeout
    a0 = st["counters"]["connect_attempts"]
    wait_for(lambda: v6.counters().get("connect_attempts", 0) >= a0 + 2, timeout=10, every=0.1,
             what="two more connection attempts")
    daemon = lambda: json.loads(v6.ctl("status", "--json").stdout or "{}")  # noqa: E731
    wait_for(lambda: daemon().get("mode") == "fault", timeout=10, every=0.2, what="daemon fault")
    assert "bridge" in daemon()["fault"]

    n0 = len(v6.replies())
    v6.start_virtual()  # LoLA back on the same path
    # (a loaded box may see one more flap: a new LoLA's first frames late past frame_timeout_ms)
    wait_for(lambda: v6.counters().get("connects", 0) >= 2 and v6.bridge_status()["connected"],
             timeout=15, every=0.1, what="the bridge reconnected")
    # crawling again once the operator starts it again (the daemon's fault wants a start)
    assert v6.ctl("--wait", "30", "start").returncode == 0
    wait_for(lambda: _swinging(v6.replies()[n0:]), timeout=30, every=0.2, what="crawling again")


def test_daemon_killed_mid_crawl_no_target_moves_after_its_token_goes(v6):
    """The bridge holds on the daemon's liveliness token going away, not only after the
    watchdog: the last target reaches LoLA within a frame or two of the kill (figures in
    docs/lola.md)."""
    assert v6.ctl("--wait", "60", "start").returncode == 0
    wait_for(lambda: _swinging(v6.replies()), timeout=30, every=0.2, what="crawling")
    t_kill = time.monotonic()  # CLOCK_MONOTONIC: the virtual LoLA's record uses the same clock
    v6.daemon.stop(signal.SIGKILL)
    wait_for(lambda: v6.counters().get("daemon_lost", 0) >= 1, timeout=5, every=0.02,
             what="the bridge to see the daemon's token go")
    wait_for(lambda: v6.replies()[-1]["t"] > t_kill + 1.0, timeout=10, what="a second of replies")
    rs = [r for r in v6.replies() if r["t"] > t_kill - 0.5]
    q = np.array([r["Position"] for r in rs])
    # within one connection: a reconnect (a loaded box's late frame) restarts from the measured
    # angles, which is the bridge measuring again, not the daemon's motion
    conn = np.array([r["conn"] for r in rs])
    step = np.abs(np.diff(q, axis=0)).max(axis=1) * (conn[1:] == conn[:-1])
    moved = np.flatnonzero(step > 0) + 1
    last = rs[moved[-1]]["t"] - t_kill
    print(f"kill -> last target change: {last * 1000:.1f} ms ({v6.counters()})")
    assert last <= 0.100  # issue 16: no target moves after <= 100 ms
    assert v6.bridge_status()["watchdog"] in ("hold", "relax", "relaxed")


@pytest.mark.parametrize("v6", [("--yaw-rate-dps", "1.2")], indirect=True)
def test_the_gyro_steers_against_a_drift_and_a_commanded_turn_swaps_al_and_ar(v6):
    """eq 9 closed on what a V6 senses: the virtual body turns left at 1.2 °/s in LoLA's
    gyroscope; told to go straight, the loop steers right (Al > Ar in the targets); told to turn
    left at turn.max_rate_dps (2 °/s at speed 1, more than the drift), it steers left (Ar > Al)."""
    i_l, i_r = lola.JOINTS.index("LHipRoll"), lola.JOINTS.index("RHipRoll")

    def amps(seconds=2.0):
        rs = v6.replies()
        rs = [r for r in rs if r["t"] > rs[-1]["t"] - seconds]
        q = np.array([r["Position"] for r in rs])
        return round(float(np.ptp(q[:, i_l])), 3), round(float(np.ptp(q[:, i_r])), 3)

    def effort(sign):
        def ok():
            st = v6.daemon_status()
            return st if st.get("mode") == "crawling" and sign * st["steering_effort"] > 0.2 else None
        return wait_for(ok, timeout=40, every=0.2, what=f"steering effort of sign {sign}")

    assert v6.ctl("--wait", "60", "start").returncode == 0
    st = effort(-1)
    assert st["yaw_rate_dps"] == pytest.approx(1.2, abs=0.2)  # the gyro, through the torso's pitch
    a = wait_for(lambda: (lambda a: a if a[0] > a[1] + 0.02 else None)(amps()), timeout=10,
                 every=0.2, what="Al > Ar in the hip roll targets")
    print(f"turn 0: {st['yaw_rate_dps']} °/s, effort {st['steering_effort']}, hip roll ptp {a}")
    assert v6.ctl("turn", "1").returncode == 0
    st = effort(+1)
    a = wait_for(lambda: (lambda a: a if a[1] > a[0] + 0.02 else None)(amps()), timeout=10,
                 every=0.2, what="Ar > Al in the hip roll targets")
    print(f"turn 1: {st['yaw_rate_dps']} °/s, effort {st['steering_effort']}, hip roll ptp {a}")


def test_virtual_lola_refuses_a_yaw_rate_outside_its_range():
    for bad in ("nan", "91", "fast"):
        r = run_cli("virtual-lola", "--socket", "/nonexistent/robocup", "--yaw-rate-dps", bad)
        assert r.returncode == 2 and "--yaw-rate-dps" in r.stderr and "[-90, 90]" in r.stderr
