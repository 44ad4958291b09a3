"""`crawld run` under a systemd-like supervisor: sd_notify over a real AF_UNIX datagram socket."""

import os
import signal
import socket
import time

import pytest

from .conftest import endpoint, wait_for


@pytest.fixture
def notify_socket(tmp_path):
    path = str(tmp_path / "notify.sock")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    sock.setblocking(False)
    got: list[tuple[float, str]] = []

    def drain():
        while True:
            try:
                got.append((time.monotonic(), sock.recv(4096).decode()))
            except BlockingIOError:
                return got

    yield path, drain
    sock.close()


def start_daemon(procs, path, **env):
    return procs("run", "--robot", "notify", "--listen", endpoint(), "--connect", endpoint(),
                 env={"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "200000", **env})


def pings(msgs):
    return [t for t, m in msgs if m == "WATCHDOG=1"]


def test_ready_then_watchdog_pings_at_half_the_interval_then_stopping_on_sigterm(procs,
                                                                                notify_socket):
    path, drain = notify_socket
    d = start_daemon(procs, path)
    wait_for(lambda: any(m == "READY=1" for _, m in drain()), timeout=30, what="READY=1")
    wait_for(lambda: len(pings(drain())) >= 12, timeout=30, what="12 pings")
    msgs = drain()
    ready_at = next(t for t, m in msgs if m == "READY=1")
    ts = pings(msgs)
    assert ts[0] >= ready_at - 0.01  # pings come from the running loop
    gaps = sorted(b - a for a, b in zip(ts, ts[1:]))
    median = gaps[len(gaps) // 2]
    assert 0.07 <= median <= 0.2, gaps  # WATCHDOG_USEC/2 = 100 ms
    assert any(m.startswith("STATUS=mode=") for _, m in msgs)
    d.p.send_signal(signal.SIGTERM)
    assert d.p.wait(10) == 0
    assert any(m == "STOPPING=1" for _, m in drain())


def test_pings_stop_when_the_control_loop_stalls(procs, notify_socket):
    path, drain = notify_socket
    d = start_daemon(procs, path, CRAWLD_TEST_STALL_ON_USR1="1")
    wait_for(lambda: len(pings(drain())) >= 3, timeout=30, what="pings")
    os.kill(d.p.pid, signal.SIGUSR1)
    stalled_at = time.monotonic()
    wait_for(lambda: time.monotonic() > stalled_at + 0.3, what="the hook to take effect")
    after = [t for t in pings(drain()) if t > stalled_at + 0.3]
    assert after == []
    wait_for(lambda: time.monotonic() > stalled_at + 1.5, what="1.2 s more")
    after = [t for t in pings(drain()) if t > stalled_at + 0.3]
    assert after == [] and d.p.poll() is None  # alive but silent: systemd would restart it
    d.kill()
