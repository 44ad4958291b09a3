"""A virtual NAOqi seen from outside, for tests and demos: `Process` runs one
(bridges/naoqi/virtual.py) in its own process, restartable on the same port; `Inspector` is a
qi client of its CrawldVirtual service (what it received, its model's state)."""

from __future__ import annotations

import json
import signal
import threading

import qi


class Inspector:
    """A qi client of a running virtual NAOqi: what it received (CrawldVirtual) and its state."""

    def __init__(self, url: str):
        qi.logging.setFilters("-qi.path.sdklayout")
        self.session = qi.Session()
        self.session.connect(url)
        self._svc = self.session.service("CrawldVirtual")

    def log(self, since: int = 0) -> list:
        """[[seq, monotonic s, method, {arguments}], ...] after seq `since`."""
        return json.loads(self._svc.log(since))

    def calls(self, method: str, since: int = 0) -> list:
        return [e for e in self.log(since) if e[2] == method]

    def state(self) -> dict:
        return json.loads(self._svc.state())

    def set_temperature(self, values: dict) -> None:
        """{joint: °C}: the kinematic heat model's joints at these temperatures now."""
        self._svc.set_temperature(json.dumps(values))

    def override(self, values: dict) -> None:
        """ALMemory serves these {key: value} ("nan": NaN; None clears) instead of the model."""
        self._svc.override(json.dumps(values))

    def close(self) -> None:
        self.session.close()


class Process:
    """A virtual NAOqi in its own process, restartable on the same port (tests, demos)."""

    def __init__(self, port: int, version: str = "2.1.4.13", physics: bool = False,
                 sets: tuple = (), loads: tuple = ()):
        self.port, self.version, self.physics, self.sets = port, version, physics, tuple(sets)
        self.loads = tuple(loads)  # "JOINT=FRACTION": what the kinematic model's joint holds
        self.url = f"tcp://127.0.0.1:{port}"
        self.p = None
        self.lines: list[str] = []

    def start(self, timeout: float = 20.0) -> "Process":
        import subprocess
        import sys

        args = [sys.executable, "-m", "bridges.naoqi.virtual", "--listen", self.url,
                "--naoqi", self.version] + (["--physics"] if self.physics else []) + [
                    a for kv in self.sets for a in ("--set", kv)] + [
                    a for kv in self.loads for a in ("--load", kv)]
        self.p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  text=True, start_new_session=True)
        ready = threading.Event()

        def read(out=self.p.stdout):
            for line in out:
                self.lines.append(line)
                if "ready on" in line:
                    ready.set()

        threading.Thread(target=read, daemon=True).start()
        if not ready.wait(timeout):
            self.stop()
            raise RuntimeError(f"virtual NAOqi did not start: {''.join(self.lines)[-2000:]}")
        return self

    def stop(self, sig=signal.SIGTERM, timeout: float = 10.0):
        if self.p is not None and self.p.poll() is None:
            self.p.send_signal(sig)
            try:
                self.p.wait(timeout)
            except Exception:
                self.p.kill()
                self.p.wait()
        return None if self.p is None else self.p.returncode
