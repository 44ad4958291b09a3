"""Shared test helpers: free loopback endpoints, condition waits with deadlines, processes that
are always stopped."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from crawld.zsession import free_port, open_session

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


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
        self.p = subprocess.Popen([sys.executable, "-m", "crawld.cli", *args], cwd=ROOT,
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
    return subprocess.run([sys.executable, "-m", "crawld.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def bench_json(*args: str, timeout: float = 120) -> tuple[list[str], dict]:
    """`crawld bench ... --json` as a process: (its human lines, the JSON object it ends with)."""
    r = run_cli("bench", *args, "--json", timeout=timeout)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) > 2, r.stdout  # human lines first
    return lines, json.loads(lines[-1])
