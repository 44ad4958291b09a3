"""systemd's sd_notify protocol in pure Python: datagrams "KEY=value" to $NOTIFY_SOCKET.

The watchdog ping is sent from the control loop itself (`watchdog_tick` every tick), so a
stalled loop stops the pings and systemd restarts the service. Without $NOTIFY_SOCKET (not
started by systemd) every method does nothing.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping

_PING = b"WATCHDOG=1"


class Notifier:
    """One AF_UNIX datagram socket to systemd. Sends never block: a full queue drops the
    message (a late ping is the watchdog's business, a blocked control loop is ours)."""

    def __init__(self, env: Mapping[str, str] | None = None):
        env = os.environ if env is None else env
        path = env.get("NOTIFY_SOCKET", "")
        # '@' names a socket in the abstract namespace (leading NUL byte).
        self.address = "\0" + path[1:] if path.startswith("@") else path
        self.enabled = bool(path)
        self._sock = None
        if self.enabled:
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self._sock.setblocking(False)
        # sd_watchdog_enabled(): WATCHDOG_PID, when set, must be us.
        usec = env.get("WATCHDOG_USEC", "")
        pid = env.get("WATCHDOG_PID", "")
        mine = not pid or pid == str(os.getpid())
        self.watchdog_usec = int(usec) if usec.isdigit() and int(usec) > 0 and mine else 0
        # Ping at half the interval (as sd_watchdog_enabled's documentation advises).
        self._half_ns = self.watchdog_usec * 500 if self.enabled else 0
        self._last_ping_ns: int | None = None
        self.sent = 0

    def _send(self, data: bytes) -> bool:
        if self._sock is None:
            return False
        try:
            self._sock.sendto(data, self.address)
        except (BlockingIOError, ConnectionRefusedError, FileNotFoundError, PermissionError):
            return False
        self.sent += 1
        return True

    def ready(self) -> bool:
        """READY=1: call once the control loop runs."""
        return self._send(b"READY=1")

    def status(self, text: str) -> bool:
        """STATUS=text, shown by `systemctl status` (one line: newlines would end the field)."""
        return self._send(b"STATUS=" + " ".join(text.splitlines()).encode())

    def stopping(self) -> bool:
        """STOPPING=1: shutdown has begun (before the rest posture)."""
        return self._send(b"STOPPING=1")

    def watchdog_tick(self, now_ns: int) -> bool:
        """Call every control tick with time.monotonic_ns(). Sends WATCHDOG=1 on the first call
        and then whenever half of WATCHDOG_USEC has passed since the last ping; otherwise only
        an integer comparison (no syscall, no allocation)."""
        if self._half_ns == 0:
            return False
        if self._last_ping_ns is not None and now_ns - self._last_ping_ns < self._half_ns:
            return False
        if not self._send(_PING):
            return False  # retried on the next tick
        self._last_ping_ns = now_ns
        return True

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
