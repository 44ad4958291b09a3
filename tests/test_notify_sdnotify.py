"""sd_notify over a real AF_UNIX datagram socket, as systemd receives it. The watchdog is driven
with synthetic monotonic times, so the interval logic is checked exactly."""

import os
import secrets
import socket
import threading

import pytest

from crawld.daemon.notify import Notifier

HALF_NS = 1_000_000_000  # WATCHDOG_USEC=2 s → ping every 1 s


@pytest.fixture
def systemd(tmp_path):
    """A bound datagram socket standing in for systemd's notify socket."""
    path = str(tmp_path / "notify")
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind(path)
    s.setblocking(False)
    yield path, s
    s.close()


def _pending(s: socket.socket) -> list[bytes]:
    """Every datagram queued right now (sendto on AF_UNIX has queued it before returning)."""
    out = []
    while True:
        try:
            out.append(s.recv(4096))
        except BlockingIOError:
            return out


def test_ready_status_and_stopping_arrive_as_systemd_expects(systemd):
    path, s = systemd
    n = Notifier({"NOTIFY_SOCKET": path})
    assert n.ready() and n.status("mode=crawling\njitter_p99_us=3.1") and n.stopping()
    assert _pending(s) == [b"READY=1", b"STATUS=mode=crawling jitter_p99_us=3.1", b"STOPPING=1"]
    n.close()


def test_abstract_namespace_socket_is_reached_through_the_at_sign():
    name = f"crawld-test-{secrets.token_hex(6)}"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind("\0" + name)
    s.setblocking(False)
    try:
        n = Notifier({"NOTIFY_SOCKET": "@" + name})
        assert n.ready()
        assert _pending(s) == [b"READY=1"]
    finally:
        s.close()


def test_watchdog_pings_first_tick_then_only_after_half_the_interval(systemd):
    path, s = systemd
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000"})
    t0 = 5_000_000_000
    schedule = [  # (now, expect a ping)
        (t0, True), (t0 + 10_000_000, False), (t0 + HALF_NS - 1, False), (t0 + HALF_NS, True),
        (t0 + HALF_NS + 1, False), (t0 + 2 * HALF_NS - 1, False), (t0 + 2 * HALF_NS, True),
        (t0 + 7 * HALF_NS // 2, True),  # a late tick pings at once, and re-anchors
        (t0 + 4 * HALF_NS, False), (t0 + 9 * HALF_NS // 2, True),
    ]
    for now, expected in schedule:
        assert n.watchdog_tick(now) is expected, now
        assert _pending(s) == ([b"WATCHDOG=1"] if expected else []), now


def test_only_the_loop_pings_so_a_stalled_loop_goes_silent(systemd):
    path, s = systemd
    threads = set(threading.enumerate())
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000"})
    assert set(threading.enumerate()) == threads  # no timer thread that could ping for it
    assert n.watchdog_tick(0) and _pending(s) == [b"WATCHDOG=1"]
    # The loop stalls for 3 s (no watchdog_tick calls); its next tick pings once, at once.
    assert n.watchdog_tick(3 * HALF_NS) and _pending(s) == [b"WATCHDOG=1"]


def test_watchdog_meant_for_another_pid_is_ignored(systemd):
    path, s = systemd
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000",
                  "WATCHDOG_PID": str(os.getpid() + 1)})
    assert not n.watchdog_tick(0) and not n.watchdog_tick(10 * HALF_NS)
    assert n.ready() and _pending(s) == [b"READY=1"]


def test_without_watchdog_usec_ticks_never_ping(systemd):
    path, s = systemd
    n = Notifier({"NOTIFY_SOCKET": path})
    assert not any(n.watchdog_tick(t * HALF_NS) for t in range(10))
    assert _pending(s) == []


def test_without_notify_socket_everything_is_a_silent_no_op():
    n = Notifier({"WATCHDOG_USEC": "2000000"})
    assert not n.enabled and n._sock is None
    assert (n.ready(), n.status("x"), n.stopping(), n.watchdog_tick(0)) == (False,) * 4
    assert n.sent == 0
    n.close()


def test_reads_the_real_environment_by_default(systemd, monkeypatch):
    path, s = systemd
    monkeypatch.setenv("NOTIFY_SOCKET", path)
    monkeypatch.delenv("WATCHDOG_USEC", raising=False)
    assert Notifier().ready() and _pending(s) == [b"READY=1"]


def test_a_vanished_or_full_systemd_socket_never_blocks_or_raises(systemd, tmp_path):
    path, s = systemd
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000"})
    # Nobody reads: the queue fills, sends start failing instead of blocking the loop.
    results = [n.status("x" * 512) for _ in range(5000)]
    assert results[0] and not results[-1]
    # A failed ping is retried on the next tick rather than waiting another half interval.
    assert not n.watchdog_tick(0)
    _pending(s)
    assert n.watchdog_tick(1) and _pending(s) == [b"WATCHDOG=1"]
    gone = Notifier({"NOTIFY_SOCKET": str(tmp_path / "nobody-here")})
    assert gone.ready() is False
