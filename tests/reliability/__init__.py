"""Fault injection on the real processes (`crawld bridge sim --realtime`, `crawld run`) over real
zenoh on loopback, and the harness the tests share.

Figures are taken from recorded CLOCK_MONOTONIC timestamps (time.monotonic is system-wide on
Linux, so the stamps of different processes compare): the bridge's sensor stamp_ns, the
daemon's command stamp_ns and status mode_since, the bridge's watchdog_since. Polling only
decides when to look, never what is measured.
"""

from __future__ import annotations

import json
import math
import signal
import threading
import time

import numpy as np
import zenoh

from crawld.link import protocol
from crawld.robots import NAO
from crawld.core import safety
from crawld.config import Config
from crawld.link.zsession import open_session, query_json

from ..conftest import endpoint, wait_for

CFG = Config()  # the tests run every process on the defaults
# ... but where a test is not about the bridge timeout: a realtime bridge on a shared 2-core
# test box can be starved past the robot default of 100 ms (a dead bridge is still seen at once
# through its liveliness token)
SLACK_TIMEOUT = ("--set", "daemon.bridge_timeout_ms=400")


def fallen_sample(s: protocol.Sensor) -> bool:
    """The daemon's fall criteria (crawling): IMU beyond SafetyConfig limits or torso/head down."""
    return bool(safety.fallen(s.imu_angle, CFG.safety)) or (
        CFG.safety.contact_fall and (s.contact("Torso") or s.contact("Head")))


def roll_deg(s: protocol.Sensor) -> float:
    return math.degrees(s.imu_angle[0])


class Observer:
    """Our own zenoh peer on the daemon's and the bridge's endpoints. Every sensor sample,
    command, state publication and bridge liveliness change is kept with its arrival time."""

    def __init__(self, robot: str, endpoints: list[str]):
        self.robot = robot
        self.keys = protocol.keys(robot)
        self.s = open_session([], endpoints)
        self.sensors: list[tuple[float, protocol.Sensor]] = []
        self.commands: list[tuple[float, protocol.Command]] = []
        self.states: list[tuple[float, dict]] = []
        self.bridge_alive: list[tuple[float, bool]] = []
        k = self.keys
        self._ents = [
            self.s.declare_subscriber(k["sensors"], lambda m: self.sensors.append(
                (time.monotonic(), protocol.decode_sensor(m.payload.to_bytes(), NAO.n_joints)))),
            self.s.declare_subscriber(k["command"], lambda m: self.commands.append(
                (time.monotonic(), protocol.decode_command(m.payload.to_bytes(), NAO.n_joints)))),
            self.s.declare_subscriber(f"crawl/{robot}/state", lambda m: self.states.append(
                (time.monotonic(), json.loads(m.payload.to_string())))),
            self.s.liveliness().declare_subscriber(k["alive"], lambda m: self.bridge_alive.append(
                (time.monotonic(), m.kind == zenoh.SampleKind.PUT))),
        ]

    def query(self, key: str, payload=None, timeout: float = 2.0):
        """(ok, obj) of the one reply, or None when nobody answered."""
        return query_json(self.s, key, payload, timeout)

    def status(self, timeout: float = 2.0) -> dict | None:
        r = self.query(f"crawl/{self.robot}/status", timeout=timeout)
        return r[1] if r else None

    def bridge_status(self) -> dict | None:
        r = self.query(self.keys["status"])
        return r[1] if r else None

    def cmd(self, field: str, value: str):
        return self.query(f"crawl/{self.robot}/cmd/{field}", value)

    def close(self) -> None:
        for e in self._ents:
            e.undeclare()
        self.s.close()


class Stack:
    """A sim bridge (`bridge_kind` "sim": PyBullet, or "mujoco") and a daemon as separate
    processes, plus an Observer on both."""

    def __init__(self, procs, robot: str, bridge_kind: str = "sim"):
        self.procs, self.robot, self.bridge_kind = procs, robot, bridge_kind
        self.d_ep, self.b_ep = endpoint(), endpoint()
        self.bridge = self.daemon = None
        self.obs = Observer(robot, [self.d_ep, self.b_ep])

    def start_bridge(self, *extra: str):
        self.bridge = self.procs("bridge", self.bridge_kind, "--realtime", "--robot", self.robot,
                                 "--listen", self.b_ep, "--connect", self.d_ep, *extra)
        return self.bridge

    def start_daemon(self, *extra: str):
        self.daemon = self.procs("run", "--bridge", "sim", "--robot", self.robot,
                                 "--listen", self.d_ep, "--connect", self.b_ep, *extra)
        return self.daemon

    def wait_connected(self, timeout: float = 60.0) -> dict:
        """Until the daemon reports a live bridge and drives it (a command made after now: the
        controller has its sample, so `start` can be taken)."""
        t0 = time.monotonic_ns()
        wait_for(lambda: self.obs.commands and self.obs.commands[-1][1].stamp_ns > t0,
                 timeout=timeout, every=0.05, what="commands from the daemon")
        return wait_for(lambda: (lambda s: s if s and s["bridge"]["connected"] else None)(
            self.obs.status()), timeout=timeout, every=0.05, what="daemon with a live bridge")

    def wait_mode(self, mode: str, timeout: float = 20.0) -> dict:
        def check():
            s = self.obs.status()
            if s and s["mode"] == "fault" and mode != "fault":
                raise AssertionError(f"daemon faulted while waiting for {mode}: {s['fault']}")
            return s if s and s["mode"] == mode else None
        return wait_for(check, timeout=timeout, every=0.02, what=f"mode {mode}")

    def start_crawling(self) -> None:
        """`start`, then wait until crawling with the CPG visibly moving the limbs."""
        ok, rep = self.obs.cmd("mode", "start")
        assert ok, rep
        self.wait_mode("crawling")
        self.wait_cpg_moving()

    def wait_cpg_moving(self, amount: float = 0.2, timeout: float = 10.0) -> None:
        """State publications after now show the CPG's x moving by `amount` (it is crawling)."""
        t0 = time.monotonic()

        def moved():
            xs = [st["cpg"]["x"][0] for t, st in list(self.obs.states) if t > t0
                  and st["mode"] == "crawling"]
            return len(xs) > 1 and max(xs) - min(xs) > amount
        wait_for(moved, timeout=timeout, every=0.02, what="the CPG moving")

    def close(self) -> None:
        self.obs.close()


def sigkill(proc) -> float:
    """SIGKILL a Proc; return the CLOCK_MONOTONIC time just before the signal was sent."""
    t = time.monotonic()
    proc.p.send_signal(signal.SIGKILL)
    proc.p.wait(10)
    return t


def ms(seconds: float) -> float:
    return round(seconds * 1000.0, 1)


def summary(values_ms: list[float]) -> str:
    a = np.asarray(values_ms)
    return f"n {len(a)}, min {a.min():.1f}, median {np.median(a):.1f}, max {a.max():.1f} ms"
