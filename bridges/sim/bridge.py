"""`crawld bridge sim` and `crawld bridge mujoco`: the simulated NAO (PyBullet or MuJoCo, one World
interface, bridges/sim/world.py) behind the bridge protocol.

realtime: physics paced by the wall clock at the control rate; the latest command is applied
each period (watchdog: hold, then relax). lockstep: exactly one control period of physics per
command that answers the latest sensor sample, then the next sample — deterministic, as fast as
the CPU allows; the daemon ticks on our samples (its clock is our sim time).
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time

import numpy as np

from bridges.common import BridgeServer, Watchdog, parse_json_object, serve
from crawld.config import Config

log = logging.getLogger("crawld.bridge.sim")

MAX_PUSH_N = 500.0
MAX_PUSH_S = 5.0


def parse_push(text: str) -> tuple[list[float], float]:
    """Validate a bridge/sim/push payload {"force": [fx, fy, fz], "duration": s}."""
    obj = parse_json_object(text, "push")
    force, duration = obj.get("force"), obj.get("duration", 0.1)
    if (not isinstance(force, list) or len(force) != 3
            or not all(isinstance(f, (int, float)) and not isinstance(f, bool) for f in force)
            or not all(math.isfinite(f) and abs(f) <= MAX_PUSH_N for f in force)):
        raise ValueError(f"push.force: expected [fx, fy, fz] newtons, each within ±{MAX_PUSH_N}")
    if (not isinstance(duration, (int, float)) or isinstance(duration, bool)
            or not math.isfinite(duration) or not 0 < duration <= MAX_PUSH_S):
        raise ValueError(f"push.duration: expected seconds in (0, {MAX_PUSH_S}]")
    return [float(f) for f in force], float(duration)


# the least share of its time the realtime loop sleeps, however slow its physics
IDLE_SHARE = 0.25


class SimBridge:
    """Runs a World (either engine) behind a BridgeServer; all physics calls happen on the run()
    thread."""

    def __init__(self, world, server: BridgeServer, cfg: Config, lockstep: bool):
        self.world, self.server, self.cfg, self.lockstep = world, server, cfg, lockstep
        self.period = 1.0 / cfg.sim.control_hz
        b = cfg.bridge
        self.watchdog = Watchdog(b.watchdog_ms / 1000.0, b.relax_after_s, b.relax_ramp_s)
        self._requests: queue.Queue = queue.Queue()
        self._applied_seq = 0
        self._fresh = 0  # a command answering a sample older than this was made for another world
        self._wd = ("waiting", time.monotonic())  # (state, since) as last applied by run()
        self.targets = world.sensors().q.copy()
        self.stiffness = np.ones_like(self.targets)
        self.speed_limit = None
        self.steps = 0
        server.queryable(server.keys["sim_reset"], self._on_reset)
        server.queryable(server.keys["sim_push"], self._on_push)

    # Queries arrive on zenoh threads; the physics is driven from run() only.
    def _call(self, fn, timeout: float = 5.0):
        done, box = threading.Event(), {}

        def job():
            try:
                box["value"] = fn()
            except Exception as e:  # reported to the querier
                box["error"] = e
            done.set()

        self._requests.put(job)
        if not done.wait(timeout):
            raise ValueError("simulation busy: request timed out")
        if "error" in box:
            raise ValueError(str(box["error"]))
        return box.get("value", {})

    def _on_reset(self, text: str) -> dict:
        def job():
            self.world.reset()
            self.targets = self.world.sensors().q.copy()
            self.stiffness = np.ones_like(self.targets)
            # A new world: commands queued while resetting (or answering an old sample) must not
            # drive it (they relaxed a reset robot), and the watchdog starts afresh, as at boot.
            self.watchdog.last = None
            s = self.world.sensors()
            s.ack = self._applied_seq
            self.server.publish(s)
            self._fresh = self.server.seq
            return {"sim_time": self.world.sim_time}

        return self._call(job)

    def _on_push(self, text: str) -> dict:
        force, duration = parse_push(text)
        return self._call(lambda: (self.world.push(force, duration), {"force": force,
                                                                      "duration": duration})[1])

    def _serve_requests(self) -> None:
        while True:
            try:
                self._requests.get_nowait()()
            except queue.Empty:
                return

    def status(self) -> dict:
        now, wd = time.monotonic(), self._wd
        return {
            "mode": "lockstep" if self.lockstep else "realtime",
            "engine": self.world.engine,
            "rate_hz": self.cfg.sim.control_hz,
            "physics_hz": self.cfg.sim.physics_hz,
            "sim_time": self.world.sim_time,
            "watchdog": self.watchdog.state(now),
            "watchdog_ms": self.cfg.bridge.watchdog_ms,
            "relax_after_s": self.cfg.bridge.relax_after_s,
            "stiffness_scale": self.watchdog.stiffness_scale(now),
            # what run() applied last and since when (CLOCK_MONOTONIC s): hold latency figures
            "watchdog_applied": wd[0],
            "watchdog_since": wd[1],
        }

    def _take_command(self, cmd, now: float) -> None:
        if cmd is not None and cmd.seq != self._applied_seq and cmd.ack >= self._fresh:
            self._applied_seq = cmd.seq
            self.watchdog.command_received(now)
            self.targets, self.stiffness, self.speed_limit = cmd.q, cmd.stiffness, cmd.speed_limit

    def _step_and_publish(self, now: float) -> None:
        scale = self.watchdog.stiffness_scale(now)
        state = self.watchdog.state(now)
        if state != self._wd[0]:
            self._wd = (state, now)
        self.world.apply(self.targets, self.stiffness * scale, self.speed_limit)
        self.world.step(self.period)
        self.steps += 1
        s = self.world.sensors()
        s.ack = self._applied_seq
        self.server.publish(s)

    def start(self) -> None:
        """The first sample, before any command (what the daemon's first tick answers)."""
        self.server.publish(self.world.sensors())

    def run(self, stop: threading.Event) -> None:
        self.start()
        if self.lockstep:
            self._run_lockstep(stop)
        else:
            self._run_realtime(stop)

    def _run_lockstep(self, stop: threading.Event) -> None:
        last_sent = time.monotonic()
        while not stop.is_set():
            self._serve_requests()
            cmd = self.server.wait_command(ack=self.server.seq, timeout=0.02)
            now = time.monotonic()
            if cmd is None:
                if now - last_sent > 0.1:  # heartbeat: the daemon sees we are alive
                    self.server.republish()
                    last_sent = now
                continue
            self.answer(cmd, now)
            last_sent = now

    def answer(self, cmd, now: float | None = None) -> None:
        """Lockstep: the command that answers the latest sample, one control period of physics
        on it, then the next sample (the zenoh loop above and the in-process link,
        crawld.link.inproc, both call this)."""
        now = time.monotonic() if now is None else now
        self._take_command(cmd, now)
        self._step_and_publish(now)

    def _run_realtime(self, stop: threading.Event) -> None:
        deadline = time.monotonic()
        while not stop.is_set():
            began = time.monotonic()
            self._serve_requests()
            now = time.monotonic()
            if self.server.daemon_gone():  # hold now, not after the watchdog; nothing late applied
                late = self.server.latest()
                self._applied_seq = late.seq if late is not None else self._applied_seq
                self.watchdog.expire(now)
            self._take_command(self.server.latest(), now)
            self._step_and_publish(now)
            deadline += self.period
            left = deadline - time.monotonic()
            if left < 0:  # behind: skip missed periods rather than bunching them
                deadline += math.ceil(-left / self.period) * self.period
                left = deadline - time.monotonic()
            # Never the whole core: this loop is SCHED_FIFO, and a physics step slower than the
            # period would otherwise never sleep and starve every SCHED_OTHER thread sharing
            # its core (a daemon's zenoh threads among them: "bridge lost")
            stop.wait(max(left, IDLE_SHARE / (1 - IDLE_SHARE) * (time.monotonic() - began)))


def make_world(engine: str, cfg: Config, seed: int | None = None, gui: bool = False):
    """The simulated NAO of either engine, behind the one World interface."""
    if engine not in ("pybullet", "mujoco"):
        raise ValueError(f"engine: {engine!r}, allowed: pybullet, mujoco")
    if engine == "mujoco":
        from bridges.sim.mujoco_world import MjWorld

        return MjWorld(cfg, seed=seed)
    from bridges.sim.pybullet_world import SimWorld

    return SimWorld(cfg, seed=seed, gui=gui) if gui else SimWorld(cfg, seed=seed)


def main(args, cfg: Config) -> int:
    engine = "mujoco" if args.bridge_kind == "mujoco" else "pybullet"
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    seed = args.seed if args.seed is not None else cfg.sim.seed
    if args.gui and engine == "mujoco":
        log.error("--gui is PyBullet's window; the MuJoCo bridge runs headless")
        args.gui = False
    if args.gui:
        import os

        if not os.environ.get("DISPLAY"):
            log.error("--gui needs a display (DISPLAY is unset); running headless instead")
            args.gui = False
    world = make_world(engine, cfg, seed, gui=args.gui)
    if not args.lockstep:
        from crawld.rt import realtime_setup

        # The sim stands in for the robot's own real-time loop. Under load SCHED_OTHER left
        # 100-200 ms gaps in the sensor stream (past daemon.bridge_timeout_ms); set before the
        # session opens so zenoh's threads share the policy (no priority inversion on the GIL).
        log.info(realtime_setup(cfg.loop))
    mode = "lockstep" if args.lockstep else "realtime"
    return serve(args, cfg, "sim", "sim",
                 lambda server: SimBridge(world, server, cfg, lockstep=bool(args.lockstep)),
                 ready=f"mode={mode} engine={engine}", describe=f"{engine}, {mode}",
                 n_joints=world.robot.n_joints)
