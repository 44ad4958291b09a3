"""Child processes a tool started (a bridge, an echo peer, a robot pair): stopped together."""

from __future__ import annotations

import signal
import subprocess


def stop(procs, timeout: float = 10.0) -> None:
    """SIGTERM to every one still running, then each is waited for up to `timeout` s and
    SIGKILLed if it is still there: none outlives its tool, none is left a zombie."""
    procs = list(procs)
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
