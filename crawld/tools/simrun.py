"""`crawld sim`: the main job. A `crawld bridge sim` child process (lockstep unless --realtime)
and the daemon in this process, over the same zenoh path as on a robot; prints a summary and,
with --json, the summary object as the last stdout line."""

from __future__ import annotations

import argparse
import contextlib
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
from crawld.tools import children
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
        self.roll, self.pitch = np.zeros(n), np.zeros(n)
        self.y = np.zeros((n, 4))
        self.odom = np.full((n, 2), np.nan)  # the daemon's odometry x, y (NaN: the robot has none)
        self.fell_at: int | None = None  # the tick the fall fault was first seen on

    def __call__(self, d: Daemon, s, q, stiffness) -> None:
        if self.i < self.n:
            self.t[self.i], self.pose[self.i] = s.sim_time, s.pose
            self.roll[self.i], self.pitch[self.i] = s.imu_angle[0], s.imu_angle[1]
            self.y[self.i] = d.ctl.cpg.y
            if d.ctl.odom is not None:
                self.odom[self.i] = d.ctl.odom.odom.x, d.ctl.odom.odom.y
            self.i += 1
        if self.fell_at is None and d.ctl.fault == "fallen":
            self.fell_at = self.i

    def summary(self, i: int, period: float) -> dict:
        """What the first i ticks show (pure: a run cut at tick i would say the same)."""
        out = {"sim_seconds": round(float(self.t[i - 1] - self.t[0]) + period, 4)}
        out.update(summary.summarize(self.t[:i], self.pose[:i], self.roll[:i], self.y[:i]))
        out.update(summary.odometry(self.pose[:i], self.odom[:i]))  # against ground truth
        lc = summary.limit_cycle_variation(self.t[:i], self.pitch[:i], self.roll[:i], self.y[:i, 0])
        out.update({k: None if v is None else round(v, 4) for k, v in lc.items()})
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


LINKS = ("zenoh", "inproc")
# `crawld sim`'s options as the CLI defaults them: a caller's Namespace (sweep, tune, bench)
# names only what it sets
DEFAULTS = {"seed": None, "speed": None, "turn": None, "vx": None, "wz": None, "gait": None,
            "realtime": False, "rerun": None, "checkpoints": None, "config": None, "set": [],
            "engine": "pybullet", "link": "zenoh", "transport": "tcp"}


def run_sim(args, cfg: Config, interrupted: threading.Event | None = None,
            on_tick=()) -> dict:
    """The run, stopped early (the summary then covers the time simulated) once `interrupted`
    is set. on_tick: more of the daemon's hooks f(daemon, sensor, q, stiffness), after the
    Recorder (crawld.tools.evaluate keeps every tick's arrays). args.link (default zenoh): the bridge a child process over zenoh, or in this
    process (crawld.link.inproc, lockstep only)."""
    interrupted = interrupted or threading.Event()
    args = argparse.Namespace(**{**DEFAULTS, **vars(args)})
    if not 0 < args.seconds <= 86400:  # NaN fails too
        raise ValueError(f"--seconds {args.seconds}: allowed: more than 0, at most 86400")
    every = getattr(args, "checkpoints", None)
    if every is not None and not 0 < every <= args.seconds:
        raise ValueError(f"--checkpoints {every}: allowed: more than 0, at most --seconds")
    link = getattr(args, "link", "zenoh")
    if link not in LINKS:
        raise ValueError(f"--link {link!r}: allowed: {', '.join(LINKS)}")
    if link == "inproc" and args.realtime:
        raise ValueError("--link inproc is lockstep only: drop --realtime, or use --link zenoh")
    if link == "inproc":
        return _run(args, cfg, interrupted, every, on_tick, _inproc)
    # the daemon ↔ bridge link: TCP loopback, or Unix sockets in a folder of our own
    sockets = tempfile.mkdtemp(prefix="crawld-sim-")
    try:
        return _run(args, cfg, interrupted, every, on_tick, lambda *a: _zenoh(*a, sockets))
    finally:
        shutil.rmtree(sockets, ignore_errors=True)


@contextlib.contextmanager
def _zenoh(args, cfg: Config, seed: int, make_daemon, sockets: str):
    """A `crawld bridge sim|mujoco` child and our zenoh session to it: yields the daemon and
    whether the bridge still runs."""
    transport = getattr(args, "transport", "tcp")
    d_ep, b_ep = local_endpoint(transport, sockets), local_endpoint(transport, sockets)
    bridge = spawn_bridge(args, cfg.robot.name, b_ep, d_ep, not args.realtime, seed)
    session = open_session([d_ep], [b_ep])
    try:
        yield make_daemon(session=session), lambda: bridge.poll() is None
    finally:
        children.stop([bridge])
        session.close()


@contextlib.contextmanager
def _inproc(args, cfg: Config, seed: int, make_daemon):
    """The bridge's World and SimBridge in this process, on the in-process link."""
    from bridges.sim.bridge import SimBridge, make_world
    from crawld.link.inproc import InprocLink

    world = make_world(getattr(args, "engine", "pybullet"), cfg, seed)
    try:
        link = InprocLink(cfg.robot.name, robots.get(cfg.robot.model).n_joints)
        bridge = SimBridge(world, link, cfg, lockstep=True)
        link.answer = bridge.answer
        bridge.start()
        yield make_daemon(link=link), lambda: True
    finally:
        world.close()


def _run(args, cfg: Config, interrupted: threading.Event, every, on_tick, bridged) -> dict:
    robot = cfg.robot.name
    seed = args.seed if args.seed is not None else cfg.sim.seed
    lockstep = not args.realtime
    from crawld.telemetry import stream as tm

    # a bad --rerun spec fails here, before anything is spawned
    telemetry = tm.start(args.rerun or cfg.telemetry.rerun, cfg.telemetry, robot,
                         lossless=not args.realtime, model=robots.get(cfg.robot.model))
    made: list[Daemon] = []

    def make_daemon(session=None, link=None) -> Daemon:
        made.append(Daemon(cfg, session, robot, lockstep=lockstep, telemetry=telemetry,
                           rng=np.random.default_rng(seed), link=link))
        return made[0]

    try:
        with bridged(args, cfg, seed, make_daemon) as (d, bridge_runs):
            try:
                rec, wall = _drive(args, cfg, d, bridge_runs, interrupted, on_tick)
            finally:
                d.close()  # before its session
    finally:
        if not made and telemetry is not None:
            telemetry.close()
    if rec.i < 2:
        raise RuntimeError("interrupted before the first control period" if interrupted.is_set()
                           else "sim bridge stopped before the run finished")
    out = rec.summary(rec.i, d.period)
    if every is not None:  # whole multiples of S within the time simulated, before the last
        ticks = [round(k * every * cfg.loop.rate_hz) for k in range(1, int(args.seconds / every) + 1)]
        out["checkpoints"] = [rec.summary(i, d.period) for i in ticks if 2 <= i < rec.i]
    st = d.ctl.snapshot()
    for k in ("yaw_rate_cmd_dps", "steering_saturated", "yaw_rate_window_dps", "steering_limit_frac"):
        out[k] = st[k]  # steering_saturated: the controller's own verdict (crawld.core.saturation)
    out["heading_estimate_deg"] = st["heading_deg"]
    out["knee_lift"] = st["knee_lift"]  # switched in on a gripping floor (crawld.core.grip)
    out["protect"] = st["protect"]  # state, reason, each joint's peak temperature, battery
    out["protect"]["timeline"] = [list(e) for e in d.ctl.protect.timeline]  # its state changes
    if args.vx is not None:
        out["speed_cmd_mps"] = args.vx
    out["realtime_factor"] = round(out["sim_seconds"] / wall, 3) if wall > 0 else None
    out["loop"] = d.ticker.summary()
    out["seed"] = seed
    out["engine"] = getattr(args, "engine", "pybullet")
    out["link"] = getattr(args, "link", "zenoh")
    return out


def _drive(args, cfg: Config, d: Daemon, bridge_runs, interrupted: threading.Event, on_tick):
    """The daemon's own loop until the run's ticks are recorded: (the Recorder, wall s)."""
    n_ticks = int(round(args.seconds * cfg.loop.rate_hz))
    rec = Recorder(n_ticks)
    d.on_tick += [rec, *on_tick]  # the starter last: it removes itself while the hooks run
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
    # Lockstep is not real time: it never waits on the clock (on the inproc link the physics
    # runs in this loop), and as SCHED_FIFO it took whole cores from every other process
    log.info(realtime_setup(cfg.loop) if args.realtime
             else "lockstep: SCHED_OTHER, not real time")
    wall0 = time.perf_counter()
    stall = Stall(STALL_S)
    with gc_guard(cfg.loop.gc_freeze):
        d.run(until=lambda dd: rec.i >= n_ticks or refused or not bridge_runs()
              or interrupted.is_set() or stall(rec.i))
    wall = time.perf_counter() - wall0
    if refused:
        raise ValueError(refused[0])
    if stall.hit:
        raise RuntimeError(f"the sim stalled: no control period for {STALL_S:g} s after "
                           f"{rec.i} of {n_ticks} (bridge {'running' if bridge_runs() else 'gone'}"
                           f", {d.samples} samples, {d.commands_resent} commands resent)")
    return rec, wall


PEAKS_SHOWN = 4  # joints in the summary's peak-temperature line
STALL_S = 120.0  # wall s without a recorded control period (the bridge's start-up included)


class Stall:
    """True once `count` has not moved for `after_s` of wall time: a lockstep run that stopped
    making progress ends with an error instead of waiting for ever."""

    def __init__(self, after_s: float):
        self.after_s, self.hit = after_s, False
        self._count, self._since = -1, time.monotonic()

    def __call__(self, count: int) -> bool:
        now = time.monotonic()
        if count != self._count:
            self._count, self._since = count, now
        self.hit = now - self._since > self.after_s
        return self.hit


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
    if res["pitch_variation"] is not None:
        print(f"limit cycle (Fig 9): pitch variation {res['pitch_variation']:.3f}, "
              f"roll {res['roll_variation']:.3f}")
    lp = res["loop"]
    print(f"loop: {lp['ticks']} ticks at {lp['rate_hz']:g} Hz, compute p50 "
          f"{lp['compute_us']['p50']} µs p99 {lp['compute_us']['p99']} µs")
    pr = res["protect"]
    peaks = sorted(pr["peak_temperature_c"].items(), key=lambda jt: -jt[1])
    hottest = ", ".join(f"{j} {t:.1f}" for j, t in peaks[:PEAKS_SHOWN]) or "unknown"
    if len(peaks) > PEAKS_SHOWN:  # the iCub has 32: --json has every one
        hottest += f" (the hottest {PEAKS_SHOWN} of {len(peaks)})"
    print(f"protection: {pr['state']}" + (f" ({pr['reason']})" if pr["reason"] else "")
          + ("" if pr["battery"] is None else f", battery {pr['battery']:.3f}")
          + "; peak °C: " + hottest)
    for cp in res.get("checkpoints", []):
        print(f"first {cp['sim_seconds']:.1f} s: distance {cp['distance_m']:+.3f} m, heading "
              f"{cp['heading_change_deg']:+.1f}°, fell {cp['fell']}")
    if args.json:
        print(json.dumps(res))
    return 128 + caught[0] if caught else 0
