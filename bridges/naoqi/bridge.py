"""`crawld bridge naoqi --url tcp://HOST:PORT`: a real NAO behind the bridge protocol (libqi).

Each period (naoqi.rate_hz): read the robot → publish a sensor sample → shape the latest command
(Shaper: watchdog, safe start) → send it through the backend (bridges.naoqi.backends). NAOqi lost →
status disconnected, zenoh side keeps running, reconnect with backoff. SIGTERM/SIGINT: ramp
stiffness down, restore Autonomous Life and the fall manager if we changed them, exit 0.
"""

from __future__ import annotations

import collections
import logging
import math
import sys
import threading
import time

import numpy as np
from pydantic import ValidationError

from bridges.naoqi import backends as nb
from bridges.naoqi.health import HealthReader
from bridges.common import BridgeServer, Reconnect, refuse_other_models, serve
from bridges.shaper import Shaper
from crawld.link import protocol
from crawld.robots import NAO as robot
from crawld.config import Config, NaoqiConfig

log = logging.getLogger("crawld.bridge.naoqi")

L_HYP, R_HYP = robot.index["LHipYawPitch"], robot.index["RHipYawPitch"]


class Rate:
    """Events per second over the last second."""

    def __init__(self):
        self.times: collections.deque = collections.deque()

    def add(self, now: float) -> None:
        self.times.append(now)

    def hz(self, now: float) -> float:
        while self.times and self.times[0] < now - 1.0:
            self.times.popleft()
        return float(len(self.times))


class NaoqiBridge:
    """The bridge loop. All NAOqi calls happen on the run() thread."""

    def __init__(self, server: BridgeServer, cfg: Config):
        self.server, self.cfg, self.n = server, cfg, cfg.naoqi
        self.shaper = Shaper.from_config(cfg.bridge, self.n.stiffness_ramp_s,
                                         self.n.start_interp_s)
        self.period = 1.0 / self.n.rate_hz
        self.nao: nb.Naoqi | None = None
        self.backend: nb.Backend | None = None
        self.version = ""
        self.restore: dict = {}  # what take_over changed, to give back on exit
        self.reconnect = Reconnect(self.n.reconnect_min_s, self.n.reconnect_max_s)
        self.counters = collections.Counter()
        self.tick_rate, self.send_rate = Rate(), Rate()
        self._q_prev, self._t_prev = None, 0.0
        self._ack = 0
        self.health: HealthReader | None = None

    # --- connection ------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self.backend is not None

    def _error(self, what: str, e: Exception) -> None:
        self.server.last_error = f"{what}: {e}".strip()
        log.warning("%s", self.server.last_error)

    def _connect(self, now: float) -> None:
        self.counters["connect_attempts"] += 1
        try:
            nao = nb.Naoqi(self.n.url, self.n.user, self.n.password, self.n.call_timeout_ms)
        except Exception as e:
            return self._retry(now, f"cannot connect to NAOqi at {self.n.url}", e)
        try:
            backend = nb.open_backend(nao, self.n)
            refused = nb.take_over(nao, self.n, self.restore)
        except Exception as e:
            nao.close()
            return self._retry(now, f"NAOqi at {self.n.url}", e)
        for problem in refused:
            self.server.last_error = problem
            log.warning("%s", problem)
        self.nao, self.backend, self.version = nao, backend, nao.version
        self.health = HealthReader(nao)  # a new robot: nothing known of its health yet
        self.server.backend = backend.name
        self.reconnect.succeeded()
        self.shaper.reset()
        self._q_prev = None
        self.counters["connects"] += 1
        log.info("connected to NAOqi %s at %s, backend %s", nao.version, self.n.url, backend.name)

    def _retry(self, now: float, what: str, e: Exception) -> None:
        delay = self.reconnect.failed(now)
        self._error(f"{what} (retry in {delay:g} s)", e)

    def _lost(self, now: float, e: Exception) -> None:
        self.counters["disconnects"] += 1
        self.nao.close()
        self.nao = self.backend = None
        self._retry(now, "NAOqi lost", e)

    # --- the loop --------------------------------------------------------------------------
    def tick(self, now: float) -> None:
        be = self.backend
        be.check()
        r = be.read()
        self.counters["reads"] += 1
        dq = np.zeros(robot.n_joints) if self._q_prev is None else (
            (r.q - self._q_prev) / max(now - self._t_prev, 1e-3))
        self._q_prev, self._t_prev = r.q, now
        self.health.poll(now)  # never waits: the health read is its own future
        health, has = self.health.sample_fields(now)
        self.server.publish(protocol.Sensor(
            seq=0, stamp_ns=0, sim_time=r.robot_time, ack=self._ack, q=r.q, dq=dq,
            stiffness=r.stiffness, imu_angle=r.imu[:3], gyro=r.imu[3:6], acc=r.imu[6:9],
            battery=min(1.0, max(0.0, r.battery)), has=protocol.HAS_BATTERY | has,  # read
            **health))
        if self.server.daemon_gone():  # hold now, not after the watchdog; nothing late applied
            self.shaper.daemon_lost(now, self.server.latest())
            self.counters["daemon_lost"] += 1
        q, s = self.shaper.step(now, self.server.latest(), r.q, r.stiffness)
        if s is not None:
            be.send_stiffness(s)
            self.counters["stiffness_sends"] += 1
        if q is not None:
            q = robot.clip(q)
            q[R_HYP] = q[L_HYP]
            limit = self.shaper.cmd.speed_limit
            be.send_positions(q, limit if limit is not None else self.n.fraction_max_speed)
            self.counters["position_sends"] += 1
            self.send_rate.add(now)
            self._ack = self.shaper.cmd.seq

    def run(self, stop: threading.Event) -> None:
        deadline = time.monotonic()
        while not stop.is_set():
            now = time.monotonic()
            if not self.connected and self.reconnect.due(now):
                self._connect(now)
            if self.connected:
                try:
                    self.tick(now)
                    self.tick_rate.add(now)
                except Exception as e:  # qi raises RuntimeError for every transport failure
                    if not isinstance(e, (RuntimeError, TimeoutError)):
                        log.exception("bridge tick failed")  # a bug: visible, yet still safe
                    self._lost(now, e)
            deadline += self.period
            left = deadline - time.monotonic()
            if left > 0:
                stop.wait(left)
            else:  # behind: skip missed periods rather than bunching them
                self.counters["overruns"] += 1
                deadline += math.floor(-left / self.period) * self.period

    def safe_stop(self) -> None:
        """Exit path: stiffness down over stiffness_ramp_s (if we raised it), then give back
        Autonomous Life and the fall manager."""
        if not self.connected:
            return
        try:
            sh = self.shaper
            if sh.engaged and sh.s_out is not None and sh.s_out.max() > 0:
                s0, t0 = sh.s_out.copy(), time.monotonic()
                span = self.n.stiffness_ramp_s * float(s0.max())
                while True:
                    u = min(1.0, (time.monotonic() - t0) / span)
                    self.backend.send_stiffness(s0 * (1.0 - u))
                    if u >= 1.0:
                        break
                    time.sleep(self.period)
                log.info("stiffness ramped to 0")
            nb.give_back(self.nao, self.restore)
        except Exception as e:
            self._error("safe stop", e)
        finally:
            self.nao.close()

    def status(self) -> dict:
        now = time.monotonic()
        return {
            "bridge": "naoqi",
            "url": self.n.url,
            "connected": self.connected,
            "naoqi_version": self.version,
            "rate_hz": self.n.rate_hz,
            "loop_hz": self.tick_rate.hz(now),
            "position_rate_hz": self.send_rate.hz(now),
            **self.shaper.status(now, self.cfg.bridge),
            "reconnect_in_s": None if self.connected else round(self.reconnect.wait_s(now), 3),
            "changed_on_robot": dict(self.restore),
            "health": None if self.health is None else self.health.status(now),
            "counters": dict(self.counters),
        }


def main(args, cfg: Config) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    why = refuse_other_models(cfg, "naoqi")
    if why:
        print(f"config error: {why}", file=sys.stderr)
        return 2
    updates = {k: v for k, v in (("url", args.url), ("backend", args.backend)) if v}
    try:
        naoqi_cfg = NaoqiConfig.model_validate({**cfg.naoqi.model_dump(), **updates})
    except ValidationError as e:
        for err in e.errors():
            print(f"config error: naoqi.{err['loc'][0]} = {err['input']!r}: expected "
                  "tcp://HOST:PORT (NAOqi ≤ 2.8, port 9559) or tcps://HOST:9503 (NAOqi 2.9)",
                  file=sys.stderr)
        return 1
    cfg = cfg.model_copy(update={"naoqi": naoqi_cfg})
    if naoqi_cfg.user and naoqi_cfg.url.startswith("tcp://"):
        log.warning("naoqi.user is set but %s is not tcps://: NAOqi 2.9 takes credentials "
                    "on tcps://HOST:9503", naoqi_cfg.url)
    import qi

    qi.logging.setFilters("-qi.path.sdklayout")  # "No Application was created": expected
    n = cfg.naoqi
    return serve(args, cfg, "naoqi", n.backend, lambda server: NaoqiBridge(server, cfg),
                 ready=f"url={n.url}",
                 describe=f"NAOqi {n.url}, backend {n.backend}, {n.rate_hz:g} Hz")
