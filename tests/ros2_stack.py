"""A realtime sim bridge, the daemon, `crawld ros2` and an independent DDS peer process
(tests/ros2_peer.py), as users run them: shared by tests/test_ros2_live.py and the acceptance
measurement (tests/ros2_acceptance.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time

from crawld.link.zsession import open_session, query_json
from crawld.ros2 import dds

from .conftest import Proc, endpoint, wait_for
from .ros2_peer import free_domain

PEER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "ros2_peer.py")
# a shared 2-core box can starve the realtime bridge well beyond the robot default of 100 ms
# (tests/test_daemon_e2e.py); losing the bridge process itself is seen at once, whatever this is
TIMEOUT = ("--set", "daemon.bridge_timeout_ms=2000")


class Peer:
    """tests/ros2_peer.py as a process: send() a command, events() what it printed."""

    def __init__(self, domain: int):
        env = {**os.environ}
        env.setdefault("CYCLONEDDS_URI", dds.LOOPBACK_XML)  # the same loopback-only DDS
        self.p = subprocess.Popen([sys.executable, PEER, str(domain)], stdin=subprocess.PIPE,
                                  stdout=subprocess.PIPE, text=True, env=env,
                                  start_new_session=True)
        self.lines: list[tuple[float, dict]] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.p.stdout:
            self.lines.append((time.monotonic(), json.loads(line)))

    def send(self, **cmd) -> None:
        self.p.stdin.write(json.dumps(cmd) + "\n")
        self.p.stdin.flush()

    def events(self, kind: str, since: float = 0.0) -> list[tuple[float, dict]]:
        return [(t, e[kind]) for t, e in list(self.lines) if kind in e and t >= since]

    def stop(self) -> None:
        if self.p.poll() is None:
            try:
                self.send(exit=True)
                self.p.wait(5)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.p.kill()
                self.p.wait()


class Stack:
    def __init__(self, robot: str):
        self.robot = robot
        self.d_ep, self.b_ep = endpoint(), endpoint()
        self.domain = free_domain()
        self.bridge = Proc("bridge", "sim", "--realtime", "--robot", robot, "--listen", self.b_ep,
                           "--connect", self.d_ep)
        self.daemon = Proc("run", "--bridge", "sim", "--robot", robot, "--listen", self.d_ep,
                           "--connect", self.b_ep, *TIMEOUT)
        self.gateway = self.start_gateway()
        self.session = open_session((), [self.d_ep])
        self.states: list[tuple[float, dict]] = []
        self._sub = self.session.declare_subscriber(
            f"crawl/{robot}/state",
            lambda s: self.states.append((time.monotonic(), json.loads(s.payload.to_bytes()))))
        self.peer = Peer(self.domain)

    def start_gateway(self) -> Proc:
        return Proc("ros2", "--robot", self.robot, "--domain", str(self.domain),
                    "--connect", self.d_ep, "--connect", self.b_ep)

    def status(self) -> dict | None:
        res = query_json(self.session, f"crawl/{self.robot}/status", timeout=2.0)
        return res[1] if res and res[0] else None

    def gateway_status(self) -> dict | None:
        res = query_json(self.session, f"crawl/{self.robot}/ros2/status", timeout=2.0)
        return res[1] if res and res[0] else None

    def state(self) -> dict | None:
        return self.states[-1][1] if self.states else None

    def wait_ready(self, timeout: float = 240.0) -> None:
        """The daemon with a connected bridge, the gateway answering, the peer matched."""
        wait_for(lambda: (self.status() or {}).get("bridge", {}).get("connected"), timeout,
                 every=0.5, what="daemon with a connected bridge")
        wait_for(self.gateway_status, timeout, every=0.5, what="the gateway's status")
        ready = wait_for(lambda: self.peer.events("ready"), 60, every=0.1, what="peer ready")
        assert ready[0][1], "the peer's writers matched no gateway reader"

    def wait_state(self, cond, timeout: float, what: str) -> dict:
        return wait_for(lambda: (st := self.state()) is not None and cond(st) and st, timeout,
                        every=0.02, what=what)

    def close(self) -> None:
        self.peer.stop()
        for e in (self._sub,):
            e.undeclare()
        self.session.close()
        for p in (self.gateway, self.daemon, self.bridge):
            p.stop(timeout=10)
