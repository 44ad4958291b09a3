"""`crawld sim`: the main job. A `crawld bridge sim` child process (lockstep unless --realtime)
and the daemon in this process, over the same zenoh path as on a robot; prints a summary and,
with --json, the summary object as the last stdout line."""

from __future__ import annotations

import json
import logging
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from crawld import robots
from crawld.core import phase
from crawld.telemetry import summary
from crawld.config import Config
from crawld.daemon.service import Daemon
from crawld.rt import gc_guard, realtime_setup
from crawld.link.zsession import local_endpoint, open_session

log = logging.getLogger("crawld.sim")


class Recorder:
    """Per-tick arrays for the summary (preallocated: no growth inside the loop)."""

    def __init__(self, n: int):
        self.n, self.i = n, 0
        self.t = np.zeros(n)
        self.pose = np.zeros((n, 7))
        self.roll = np.zeros(n)
        self.y = np.zeros((n, 4))
        self.fell_at: int | None = None  # the tick the fall fault was first seen on

    def __call__(self, d: Daemon, s, q, stiffness) -> None:
        if self.i < self.n:
            self.t[self.i], self.pose[self.i], self.roll[self.i] = s.sim_time, s.pose, s.imu_angle[0]
            self.y[self.i] = d.ctl.cpg.y
            self.i += 1
        if self.fell_at is None and d.ctl.fault == "fallen":
            self.fell_at = self.i

    def summary(self, i: int, period: float) -> dict:
        """What the first i ticks show (pure: a run cut at tick i would say the same)."""
        out = {"sim_seconds": round(float(self.t[i - 1] - self.t[0]) + period, 4)}
        out.update(summary.summarize(self.t[:i], self.pose[:i], self.roll[:i], self.y[:i]))
        out["fell"] = self.fell_at is not None and self.fell_at <= i
        return out


def spawn_bridge(args, robot: str, listen: str, connect: str, lockstep: bool,
                 seed: int | None) -> subprocess.Popen:
    kind = "mujoco" if getattr(args, "engine", "pybullet") == "mujoco" else "sim"
    cmd = [sys.executable, "-m", "crawld", "bridge", kind,
           "--lockstep" if lockstep else "--realtime", "--robot", robot,
           "--listen", listen, "--connect", connect]
    if args.config:
        cmd += ["--config", args.config]
    for s in args.set:
        cmd += ["--set", s]
    if seed is not None:
        cmd += ["--seed", str(seed)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                            preexec_fn=_die_with_parent)


def _die_with_parent() -> None:
    """In the child: get SIGTERM if `crawld sim` dies, so no orphan bridge is left behind."""
    import ctypes
    import signal

    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def run_sim(args, cfg: Config, interrupted: threading.Event | None = None) -> dict:
    """The run, stopped early (the summary then covers the time simulated) once `interrupted`
    is set."""
    interrupted = interrupted or threading.Event()
    if not 0 < args.seconds <= 86400:  # NaN fails too
        raise ValueError(f"--seconds {args.seconds}: allowed: more than 0, at most 86400")
    every = getattr(args, "checkpoints", None)
    if every is not None and not 0 < every <= args.seconds:
        raise ValueError(f"--checkpoints {every}: allowed: more than 0, at most --seconds")
    robot = cfg.robot.name
    # the daemon ↔ bridge link: TCP loopback, or Unix sockets in a folder of our own
    sockets = tempfile.mkdtemp(prefix="crawld-sim-")
    try:
        return _run(args, cfg, interrupted, robot, every, sockets)
    finally:
        shutil.rmtree(sockets, ignore_errors=True)


def _run(args, cfg: Config, interrupted: threading.Event, robot: str, every, sockets: str) -> dict:
    transport = getattr(args, "transport", "tcp")
    d_ep, b_ep = local_endpoint(transport, sockets), local_endpoint(transport, sockets)
    seed = args.seed if args.seed is not None else cfg.sim.seed
    lockstep = not args.realtime
    from crawld.telemetry import stream as tm

    # a bad --rerun spec fails here, before anything is spawned
    telemetry = tm.start(args.rerun or cfg.telemetry.rerun, cfg.telemetry, robot,
                         lossless=not args.realtime, model=robots.get(cfg.robot.model))
    bridge = spawn_bridge(args, robot, b_ep, d_ep, lockstep, seed)
    session = open_session([d_ep], [b_ep])
    d = None
    try:
        d = Daemon(cfg, session, robot, lockstep=lockstep, telemetry=telemetry,
                   rng=np.random.default_rng(seed))
        n_ticks = int(round(args.seconds * cfg.loop.rate_hz))
        rec = Recorder(n_ticks)
        d.on_tick.append(rec)
        refused: list[str] = []

        def starter(dd: Daemon, *_):  # on the first tick: the controller has a sample now
            dd.on_tick.remove(starter)
            vel = None
            if args.vx is not None or args.wz is not None:
                vel = json.dumps({"vx": args.vx if args.vx is not None else
                                  float(np.interp(1.0, *zip(*cfg.commands.speed_curve))),
                                  "wz": args.wz or 0.0})
            for field, value in (("speed", args.speed), ("turn", args.turn), ("vel", vel),
                                 ("gait", args.gait), ("mode", "start")):
                if value is not None:
                    ok, reply = dd.handle(field, str(value).encode())
                    if not ok:
                        refused.append(reply["error"])
                        return

        d.on_tick.append(starter)
        log.info(realtime_setup(cfg.loop))
        wall0 = time.perf_counter()
        with gc_guard(cfg.loop.gc_freeze):
            d.run(until=lambda dd: rec.i >= n_ticks or refused or bridge.poll() is not None
                  or interrupted.is_set())
        wall = time.perf_counter() - wall0
        if refused:
            raise ValueError(refused[0])
    finally:
        if d is not None:
            d.close()
        elif telemetry is not None:
            telemetry.close()
        bridge.terminate()
        try:
            bridge.wait(10)
        except subprocess.TimeoutExpired:
            bridge.kill()
        session.close()
    if rec.i < 2:
        raise RuntimeError("interrupted before the first control period" if interrupted.is_set()
                           else "sim bridge stopped before the run finished")
    out = rec.summary(rec.i, d.period)
    if every is not None:  # whole multiples of S within the time simulated, before the last
        ticks = [round(k * every * cfg.loop.rate_hz) for k in range(1, int(args.seconds / every) + 1)]
        out["checkpoints"] = [rec.summary(i, d.period) for i in ticks if 2 <= i < rec.i]
    st = d.ctl.snapshot()
    out["yaw_rate_cmd_dps"] = st["yaw_rate_cmd_dps"]
    out["heading_estimate_deg"] = st["heading_deg"]
    out["knee_lift"] = st["knee_lift"]  # switched in on a gripping floor (crawld.core.grip)
    if args.vx is not None:
        out["speed_cmd_mps"] = args.vx
    out["realtime_factor"] = round(out["sim_seconds"] / wall, 3) if wall > 0 else None
    out["loop"] = d.ticker.summary()
    out["seed"] = seed
    out["engine"] = getattr(args, "engine", "pybullet")
    return out


def main(args, cfg: Config) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(name)s %(levelname)s %(message)s")
    # SIGINT (Ctrl-C, to us alone or our process group) and SIGTERM end the run early: the
    # bridge is stopped, the summary covers the time simulated, the recording is closed
    interrupted, caught = threading.Event(), []

    def on_signal(signum, _frame):
        caught.append(signum)
        interrupted.set()
        for sig in (signal.SIGINT, signal.SIGTERM):  # a second one ends us at once
            signal.signal(sig, signal.SIG_DFL)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    try:
        res = run_sim(args, cfg, interrupted)
    except (ValueError, RuntimeError) as e:
        print(f"crawld sim: {e}", file=sys.stderr)
        return 128 + caught[0] if caught else 1
    if caught:
        res["interrupted"] = signal.Signals(caught[0]).name
        print(f"interrupted by {res['interrupted']}: the summary covers the "
              f"{res['sim_seconds']:.1f} s simulated")
    lags = res["phase_lags_deg"]
    print(f"simulated {res['sim_seconds']:.1f} s at {res['realtime_factor']}x real time "
          f"(seed {res['seed']}, {res['engine']})")
    print(f"distance {res['distance_m']:+.3f} m, lateral {res['lateral_m']:+.3f} m, "
          f"heading {res['heading_change_deg']:+.1f}°, speed {res['speed_mps']:.3f} m/s "
          f"(steady {res['steady_speed_mps']:.3f}), max roll {res['max_roll_deg']:.1f}°, "
          f"fell {res['fell']}")
    print("phase lags vs LArm: "
          + ", ".join(f"{k} {phase.round_lag(v, 1):.1f}°" for k, v in lags.items()))
    lp = res["loop"]
    print(f"loop: {lp['ticks']} ticks at {lp['rate_hz']:g} Hz, compute p50 "
          f"{lp['compute_us']['p50']} µs p99 {lp['compute_us']['p99']} µs")
    for cp in res.get("checkpoints", []):
        print(f"first {cp['sim_seconds']:.1f} s: distance {cp['distance_m']:+.3f} m, heading "
              f"{cp['heading_change_deg']:+.1f}°, fell {cp['fell']}")
    if args.json:
        print(json.dumps(res))
    return 128 + caught[0] if caught else 0
