"""Shared test helpers: free loopback endpoints, condition waits with deadlines, processes that
are always stopped."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from crawld.tools.benches import fleetnet
from crawld.link.zsession import free_port, open_session

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# Modules whose assertions bound real time (hold and fault latencies, stream rates, frames
# answered within 12 ms, ticker overruns, systemd watchdog pings): `make test` runs them one at
# a time at normal priority beside the rest, which runs under `nice` (Makefile), so that a
# neighbour's physics takes only the CPU they leave and never eats the margin they measure.
REALTIME = {"test_daemon_e2e", "test_daemon_notify", "test_latency_bench", "test_lola_bridge",
            "test_lola_fuzz", "test_loop_bench", "test_loop_rt", "test_loop_ticker",
            "test_naoqi_bridge", "test_naoqi_e2e", "test_naoqi_virtual", "test_notify_sdnotify",
            "test_ros2_live"}


# In tests/reliability/ but bounding no time (every wait is a functional deadline of seconds):
# it runs with the physics, not in the real-time pass.
NOT_REALTIME = {"test_command_fuzz"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        path = item.path
        if (path.parent.name == "reliability" and path.stem not in NOT_REALTIME
                or path.stem in REALTIME):
            item.add_marker(pytest.mark.realtime)


def wait_for(cond, timeout: float = 10.0, every: float = 0.01, what: str = "condition"):
    """Poll cond() until truthy; return its value or fail after timeout seconds."""
    deadline = time.monotonic() + timeout
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(every)


def wait_equal(get, want, timeout: float = 10.0, every: float = 0.01, what: str = "value"):
    """Poll get() until it equals want; on failure the message ends with the last value seen."""
    seen: list = []
    try:
        return wait_for(lambda: (seen.append(get()), seen[-1] == want)[1], timeout=timeout,
                        every=every, what=what)
    except AssertionError as e:
        raise AssertionError(f"{e}; last seen {seen[-1:]}") from None


def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture
def session_pair():
    """Two zenoh peer sessions connected over loopback (A listens, B connects)."""
    ep = endpoint()
    a = open_session([ep])
    b = open_session([], [ep])
    yield a, b
    b.close()
    a.close()


class Proc:
    """A crawld subprocess, always stopped at teardown. Its output goes to a file, not a pipe:
    a pipe nobody reads fills at 64 KB and then blocks the process on its next log line."""

    def __init__(self, *args: str, env=None):
        self.args = list(args)
        self.log = tempfile.TemporaryFile("w+", encoding="utf-8")
        self._sent: set[int] = set()
        self.p = subprocess.Popen([sys.executable, "-m", "crawld", *args], cwd=ROOT,
                                  stdout=self.log, stderr=subprocess.STDOUT, text=True,
                                  env={**os.environ, "PYTHONFAULTHANDLER": "1", **(env or {})},
                                  start_new_session=True)  # a crash prints its Python stacks

    def send(self, sig=signal.SIGTERM) -> None:
        """Send sig once to a running process (a second stop() does not send it again)."""
        if self.p.poll() is None and sig not in self._sent:
            self.p.send_signal(sig)
            self._sent.add(sig)

    def stop(self, sig=signal.SIGTERM, timeout: float = 10.0) -> int:
        """Signal (unless already signalled with it), wait up to timeout, then SIGKILL."""
        if self.p.poll() is None:
            self.send(sig)
            try:
                self.p.wait(timeout)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        return self.p.returncode

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait()

    def output(self) -> str:
        """Everything the process printed so far."""
        self.log.seek(0)
        return self.log.read()

    def tail(self, lines: int = 40) -> str:
        return "".join(self.output().splitlines(keepends=True)[-lines:])


@pytest.fixture
def procs():
    """Start processes with procs(*args); every one is stopped at teardown, and its last lines
    printed (pytest shows them when the test failed)."""
    started: list[Proc] = []

    def start(*args, env=None) -> Proc:
        p = Proc(*args, env=env)
        started.append(p)
        return p

    yield start
    # all at once, as `systemctl stop` of a robot's units: a daemon whose bridge goes rests no
    # longer (crawld.daemon.service.Daemon.shutdown), one by one it rested for 5 s each test
    for p in started:
        p.send(signal.SIGTERM)
    deadline = time.monotonic() + 5.0
    for p in started:
        code = p.stop(timeout=max(0.1, deadline - time.monotonic()))
        print(f"--- crawld {' '.join(p.args)} (exit {code}):\n{p.tail()}")
        p.log.close()


def run_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "crawld", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def sensor_bytes(seq: int, **fields) -> bytes:
    """A NAO sensor sample's bytes, at the crawl posture, for a bridge side written by hand
    (fields: any Sensor field, e.g. battery=0.8, has=protocol.HAS_BATTERY)."""
    import numpy as np

    from crawld.link import protocol
    from crawld.robots import NAO

    n = NAO.n_joints
    base = dict(seq=seq, stamp_ns=0, sim_time=0.01 * seq, ack=0, q=NAO.crawl().copy(),
                dq=np.zeros(n), stiffness=np.ones(n), imu_angle=np.array([0.0, 0.5, 0.0]),
                gyro=np.zeros(3), acc=np.array([0, 0, 9.81]), contacts=0b1111)
    return protocol.encode_sensor(protocol.Sensor(**{**base, **fields}))


def ctl_fleet(*args: str) -> dict:
    """`crawld ctl ... fleet --json` (args: how ctl reaches the fleet, its --timeout among
    them): {robot: its row}, {} when ctl found none (exit 2) — a test polls it."""
    r = run_cli("ctl", *args, "fleet", "--json")
    if r.returncode != 0:
        return {}
    return {row["robot"]: row for row in json.loads(r.stdout.strip().splitlines()[-1])["robots"]}


def fleet_modes(*args: str) -> dict:
    """{robot: (mode, fault)} from ctl_fleet."""
    return {name: (row.get("mode"), row.get("fault")) for name, row in ctl_fleet(*args).items()}


def bench_json(*args: str, timeout: float = 120) -> tuple[list[str], dict]:
    """`crawld bench ... --json` as a process: (its human lines, the JSON object it ends with)."""
    r = run_cli("bench", *args, "--json", timeout=timeout)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) > 2, r.stdout  # human lines first
    return lines, json.loads(lines[-1])


ROUTER = os.path.join(ROOT, "deploy", "crawld-router")


class Router:
    """A crawld-router process (deploy/crawld-router, or an installed copy) on a router json5,
    with a real NOTIFY_SOCKET: expect(b"READY=1") waits until it listens. stop() always ends
    it (SIGTERM, then SIGKILL) and closes the socket."""

    def __init__(self, config, script: str = ROUTER):
        self.dir = tempfile.mkdtemp(prefix="crawld-notify-")  # short: AF_UNIX paths ≤ 107 bytes
        self.notify_path = os.path.join(self.dir, "notify.sock")
        self.notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.notify.bind(self.notify_path)
        self.p = subprocess.Popen(
            [sys.executable, str(script), "--config", str(config)],
            cwd=ROOT, env={**os.environ, "NOTIFY_SOCKET": self.notify_path},
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)

    def expect(self, message: bytes, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        seen = []
        while time.monotonic() < deadline:
            if self.p.poll() is not None and message != b"STOPPING=1":
                raise AssertionError(f"router exited {self.p.returncode}: {self.p.stdout.read()}")
            self.notify.settimeout(0.2)
            try:
                msg = self.notify.recv(4096)
            except TimeoutError:
                continue
            seen.append(msg)
            if msg == message:
                return
        raise AssertionError(f"no {message!r} from the router within {timeout} s, got {seen}")

    def stop(self) -> int:
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        self.notify.close()
        shutil.rmtree(self.dir, ignore_errors=True)
        return self.p.returncode


@pytest.fixture(scope="module")
def routers(tmp_path_factory):
    """Start crawld-routers, each on a free loopback port and READY when returned; every one
    is stopped when the module's tests are done. routers(zdir) points the json5 files of zdir
    (router.json5 and its clients, as install.sh or `crawld acl` wrote them) at the port and
    runs zdir/router.json5; routers() runs a plain router (no authentication or access
    control), linked to another's endpoint with connect=. script: an installed copy."""
    started: list[Router] = []
    plain = tmp_path_factory.mktemp("routers")

    def start(zdir=None, connect: str | None = None, script=ROUTER) -> Router:
        port = free_port()
        ep = f"tcp/127.0.0.1:{port}"
        if zdir is not None:
            config = Path(zdir) / "router.json5"
            fleetnet.point_at(zdir, ep)
        else:
            config = fleetnet.router_config(plain / f"router-{port}.json5", ep, connect)
        r = Router(config, script=script)
        r.port, r.endpoint = port, ep
        started.append(r)
        r.expect(b"READY=1")
        return r

    yield start
    for r in reversed(started):
        r.stop()
