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

import pytest

from crawld.tools.benches import fleetnet
from crawld.link.zsession import free_port, open_session

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# Modules whose assertions bound real time (hold and fault latencies, stream rates, frames
# answered within 12 ms, ticker overruns, systemd watchdog pings): `make test` runs them on
# their own after the rest, which it runs two at a time (pytest-xdist), so that a neighbour's
# physics never eats the margin they measure.
REALTIME = {"test_daemon_e2e", "test_daemon_notify", "test_latency_bench", "test_lola_bridge",
            "test_lola_fuzz", "test_loop_bench", "test_loop_rt", "test_loop_ticker",
            "test_naoqi_bridge", "test_naoqi_e2e", "test_naoqi_virtual", "test_notify_sdnotify"}


# In tests/reliability/ but bounding no time (every wait is a functional deadline of seconds):
# it runs beside the physics, not in the serial pass.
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
    """A crawld subprocess with captured output, always stopped at teardown."""

    def __init__(self, *args: str, env=None):
        self.args = list(args)
        self.p = subprocess.Popen([sys.executable, "-m", "crawld", *args], cwd=ROOT,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  env={**os.environ, **(env or {})}, start_new_session=True)

    def stop(self, sig=signal.SIGTERM, timeout: float = 10.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(sig)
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
        return self.p.stdout.read() if self.p.stdout else ""


@pytest.fixture
def procs():
    """Start processes with procs(*args); every one is killed at teardown."""
    started: list[Proc] = []

    def start(*args, env=None) -> Proc:
        p = Proc(*args, env=env)
        started.append(p)
        return p

    yield start
    for p in started:
        p.stop(timeout=5)


def run_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "crawld", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def bench_json(*args: str, timeout: float = 120) -> tuple[list[str], dict]:
    """`crawld bench ... --json` as a process: (its human lines, the JSON object it ends with)."""
    r = run_cli("bench", *args, "--json", timeout=timeout)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) > 2, r.stdout  # human lines first
    return lines, json.loads(lines[-1])


ROUTER = os.path.join(ROOT, "deploy", "crawld-router")


def point_at(zdir, port: int) -> str:
    """crawld.tools.benches.fleetnet.point_at on tcp/127.0.0.1:port."""
    return fleetnet.point_at(zdir, f"tcp/127.0.0.1:{port}")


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
