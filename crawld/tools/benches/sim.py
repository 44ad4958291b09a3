"""`crawld bench sim [--engine pybullet|mujoco|both] [--model NAME]`: lockstep real-time factor of
the simulated robot of robot.model (bridges.sim.pybullet_world on PyBullet, bridges.sim.mujoco_world on MuJoCo;
both: in this process, their periods in alternating stretches, and the ratio). Beside each:
`crawld sim --link inproc` against its own bare physics in the same run
(crawld.tools.benches.inproc).

The measured run is what the lockstep bridge does per control period: apply a command, step
one period of physics, read the sensors. The command is an open-loop crawl (sinusoidal
shoulders and hips, elbow lift in swing) at 100 Hz, so the contacts are those of real use.
The baseline, in the same run, is a second world with the same seed fed the same commands
and stepped with bare engine steps (World.physics) timed alone: the world is deterministic, so that
is exactly the physics of the measured run without any of our per-period Python work.

The echo floor (`--echo tcp|unixsock`, one engine): a third world does the lockstep period again
and after each one a bare zenoh round trip to an echo process (crawld.tools.benches.latency.Echo),
at the cadence `crawld sim` has. That is `crawld sim` with a daemon that answers at once and
computes nothing: the best factor the two-process lockstep reaches over that transport here.

Another robot than the NAO (`--model icub`) is measured beside the NAO on the same engines,
interleaved in the same run, and their ratio reported (`<model>_vs_nao_<engine>`): issue 28 asks
the MuJoCo iCub for ≥ 0.4 × the MuJoCo NAO's factor measured in the same session, so a loaded box
falls on both.
"""

from __future__ import annotations

import gc
import json
import math
import os
import tempfile
import time

import numpy as np

from bridges.sim.bridge import make_world
from bridges.sim.world import World
from crawld import config as cfgmod
from crawld import robots
from crawld.config import Config
from crawld.core.extended import ELBOW_ROLL, SIDE
from crawld.tools.benches import inproc

TARGET = {"pybullet": 20.0, "mujoco": 50.0}  # DESIGN.md; issue 15 for MuJoCo
LIMIT = {"pybullet": "PyBullet stepSimulation ({n} joint-motor rows + contacts per step)",
         "mujoco": "MuJoCo mj_step ({n} position servos + contacts per step)"}
SERVOS = {"nao": 24}  # the NAO's 26 joints less the two hands, which the worlds do not drive
# Open-loop crawl (crawl-findings.md amplitudes), so the contacts are those of real use:
# limb phases, stride frequency, ShoulderPitch/HipPitch rad per unit x, elbow lift in swing.
PHASES = {"LArm": 0.0, "RArm": math.pi, "LLeg": math.pi, "RLeg": 0.0}
STRIDE_HZ = 0.8
A_ARM, A_LEG, L_ELB = 0.15, 0.25, 0.9


def open_loop_crawl(periods: int, period: float, elbow_lift: float = L_ELB,
                    robot: robots.Robot | None = None) -> np.ndarray:
    """periods × n_joints targets around the robot's crawl posture: x = cos, y = sin of each
    limb's phase (y < 0 swing, the limb moving forward); each cell's main joint (shoulder or
    hip pitch) = posture − A·x, the elbow bent by elbow_lift·max(0, −y) in swing. Written in
    NAO's joint senses, turned into the robot's by its role_sign as crawld.core.extended does
    (the iCub's hip pitch flexes positive: its legs go forward with −A·x negated)."""
    robot = robot or robots.NAO
    sign = dict(zip(robot.map_index.tolist(), robot.role_sign.tolist()))
    elbows, elbow_sign = robot.map_index[ELBOW_ROLL], robot.role_sign[ELBOW_ROLL]
    out = np.tile(robot.crawl(), (periods, 1))
    t = np.arange(periods) * period
    for limb, offset in PHASES.items():
        phase = 2 * math.pi * STRIDE_HZ * t + offset
        x, swing = np.cos(phase), np.maximum(0.0, -np.sin(phase))
        main = robot.index[robot.main_joint[limb]]
        arm = limb.endswith("Arm")
        out[:, main] -= sign.get(main, 1.0) * (A_ARM if arm else A_LEG) * x
        if arm:  # NAO's elbow bends negative on the left, positive on the right (SIDE)
            s = 0 if limb[0] == "L" else 1
            out[:, elbows[s]] -= elbow_sign[s] * SIDE[s] * elbow_lift * swing
    return robot.clip(out)


def _interleaved(measured: World, replay: World, commands: np.ndarray, period: float) -> dict:
    """Per period: the measured world does apply + step + sensors, the replay world (same seed,
    so the same physics) does apply + bare engine steps, timed alone. Interleaving them
    exposes both to the same load from other processes on the box."""
    one = np.ones(commands.shape[1])
    n = round(period * replay.cfg.sim.physics_hz)
    clock, cpu = time.perf_counter, time.process_time
    keys = ("apply", "step", "sensors", "wall", "cpu", "physics", "physics_cpu")
    spent = dict.fromkeys(keys, 0.0)
    gc.collect()
    gc.disable()
    try:
        for q in commands:
            c0, t0 = cpu(), clock()
            measured.apply(q, one)
            t1 = clock()
            measured.step(period)
            t2 = clock()
            measured.sensors()
            t3, c3 = clock(), cpu()
            replay.apply(q, one)
            replay.drive(period)
            c4, t4 = cpu(), clock()
            replay.physics(n)
            t5, c5 = clock(), cpu()
            spent["apply"] += t1 - t0
            spent["step"] += t2 - t1
            spent["sensors"] += t3 - t2
            spent["wall"] += t3 - t0
            spent["cpu"] += c3 - c0
            spent["physics"] += t5 - t4
            spent["physics_cpu"] += c5 - c4
    finally:
        gc.enable()
    return spent


def _with_echo(world: World, echo, commands: np.ndarray, period: float) -> tuple[float, np.ndarray]:
    """Per period the lockstep world's apply + step + sensors, then one round trip to the echo:
    (the world's wall seconds, each round trip's ns)."""
    one = np.ones(commands.shape[1])
    clock, wall, rtt = time.perf_counter, 0.0, np.zeros(len(commands), np.int64)
    gc.collect()
    gc.disable()
    try:
        for i, q in enumerate(commands):
            t0 = clock()
            world.apply(q, one)
            world.step(period)
            world.sensors()
            wall += clock() - t0
            ns = echo.round_trip()
            if ns is None:
                raise RuntimeError("the echo stopped answering")
            rtt[i] = ns
    finally:
        gc.enable()
    return wall, rtt


def echo_floor(engine: str, cfg: Config, seconds: float, transport: str, baseline: float) -> dict:
    """The lockstep period plus a bare zenoh round trip, over `transport`: the factor `crawld
    sim` would reach with a daemon that takes no time, and its ratio to the bare-physics
    `baseline` factor measured just before."""
    from crawld.tools.benches.latency import Echo, stats

    period = 1.0 / cfg.sim.control_hz
    commands = open_loop_crawl(round(seconds / period), period, robot=robots.get(cfg.robot.model))
    world = make_world(engine, cfg)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            echo = Echo(transport, tmp)
            try:
                wall, rtt = _with_echo(world, echo, commands, period)
            finally:
                echo.close()
    finally:
        world.close()
    sim_s, total = len(commands) * period, wall + rtt.sum() / 1e9
    return {
        "transport": transport,
        "rtt_us": stats(rtt / 1e3),
        "lockstep_realtime_factor": round(sim_s / wall, 2),
        "realtime_factor": round(sim_s / total, 2),
        "transport_share": round(rtt.sum() / 1e9 / total, 3),
        "ratio_to_baseline": round(sim_s / total / baseline, 3),
    }


class _Run:
    """One engine's measured and replay worlds of cfg's robot, its commands and the time spent
    so far."""

    def __init__(self, engine: str, cfg: Config, seconds: float):
        self.engine, self.cfg = engine, cfg
        self.robot = robots.get(cfg.robot.model)
        self.period = 1.0 / cfg.sim.control_hz
        self.commands = open_loop_crawl(round(seconds / self.period), self.period,
                                        robot=self.robot)
        self.measured, self.replay = make_world(engine, cfg), make_world(engine, cfg)
        self.spent: dict[str, float] = {}

    def run(self, lo: int, hi: int) -> None:
        part = _interleaved(self.measured, self.replay, self.commands[lo:hi], self.period)
        for k, v in part.items():
            self.spent[k] = self.spent.get(k, 0.0) + v

    def result(self) -> dict:
        try:
            distance = float(self.measured.torso_pose()[0][0])
            # the baseline is only the same physics if both worlds ended bit-identical
            identical = all(np.array_equal(a, b) for a, b in zip(self.measured.base_pose(),
                                                                 self.replay.base_pose()))
        finally:
            self.measured.close()
            self.replay.close()
        return _figures(self.engine, self.cfg, len(self.commands), self.period, self.spent,
                        distance, identical, self.robot)


def measure(engine: str, cfg: Config, seconds: float) -> dict:
    r = _Run(engine, cfg, seconds)
    r.run(0, len(r.commands))
    return r.result()


def measure_both(cfg: Config, seconds: float, segments: int = 10) -> dict[str, dict]:
    """Both engines, their periods interleaved in `segments` alternating stretches, so that a
    change of load on the box falls on both and the ratio stays the engines' own."""
    runs = interleaved([_Run(e, cfg, seconds) for e in ("pybullet", "mujoco")], segments)
    return {r["engine"]: r for r in runs}


def interleaved(runs: list[_Run], segments: int = 10) -> list[dict]:
    """The runs' periods in `segments` alternating stretches (the same number of periods
    each): a change of load on the box falls on all of them, so their ratios are their own."""
    n = len(runs[0].commands)
    cuts = [round(i * n / segments) for i in range(segments + 1)]
    for lo, hi in zip(cuts, cuts[1:]):
        for r in runs:
            r.run(lo, hi)
    return [r.result() for r in runs]


def nao_config(args) -> Config:
    """The user's config file and --set with robot.model = nao: the NAO the other robot is
    measured beside, with the same rates and solver."""
    return cfgmod.load(getattr(args, "config", None),
                       [*(getattr(args, "set", None) or []), "robot.model=nao"])


def beside_nao(engines, cfg: Config, nao_cfg: Config, seconds: float) -> dict:
    """cfg's robot on each engine and the NAO on the same engines, all interleaved: each
    engine's figures of cfg's robot, `nao_<engine>` the NAO's and `<model>_vs_nao_<engine>`
    the ratio of their lockstep factors (issue 28: MuJoCo iCub ≥ 0.4 × MuJoCo NAO)."""
    runs = [_Run(e, c, seconds) for c in (cfg, nao_cfg) for e in engines]
    res = interleaved(runs)
    out = {r["engine"]: r for r in res[:len(engines)]}
    for r in res[len(engines):]:
        e = r["engine"]
        out[f"nao_{e}"] = r
        out[f"{cfg.robot.model}_vs_nao_{e}"] = round(
            out[e]["realtime_factor"] / r["realtime_factor"], 3)
    return out


def _one_beside_nao(engine: str, cfg: Config, nao_cfg: Config, seconds: float) -> dict:
    """One engine's figures of cfg's robot, with the NAO's and the ratio as fields in them."""
    runs = beside_nao((engine,), cfg, nao_cfg, seconds)
    result = runs.pop(engine)
    return {**result, **runs}


def _print_beside_nao(result: dict, model: str) -> None:
    for e, name in (("pybullet", "PyBullet"), ("mujoco", "MuJoCo")):
        nao, ratio = result.get(f"nao_{e}"), result.get(f"{model}_vs_nao_{e}")
        if nao is None:
            continue
        print(f"{name} NAO beside it, interleaved: {nao['realtime_factor']:.2f}x real time "
              f"(baseline {nao['baseline_realtime_factor']:.2f}x); {model} / NAO: {ratio:.2f}")


def _figures(engine: str, cfg: Config, periods: int, period: float, run: dict, distance: float,
             identical: bool, robot: robots.Robot) -> dict:
    sim_s = periods * period
    steps = periods * round(period * cfg.sim.physics_hz)
    physics = run["physics"]
    rtf, cpu_rtf, base_rtf = sim_s / run["wall"], sim_s / run["cpu"], sim_s / physics
    shares = {
        "physics": physics / run["wall"],
        "step_python": max(0.0, run["step"] - physics) / run["wall"],
        "apply": run["apply"] / run["wall"],
        "sensors": run["sensors"] / run["wall"],
    }
    # physics is timed on the replay world, the rest on the run itself: on a busy box the two
    # runs' timers can add up past the wall time, so the shares are scaled back to a whole
    total = sum(shares.values())
    if total > 1.0:
        shares = {k: v / total for k, v in shares.items()}
    shares["loop"] = max(0.0, 1.0 - sum(shares.values()))
    return {
        "engine": engine,
        "model": robot.name,
        "realtime_factor": round(rtf, 2),
        "baseline_realtime_factor": round(base_rtf, 2),
        "cpu_realtime_factor": round(cpu_rtf, 2),
        "baseline_cpu_realtime_factor": round(sim_s / run["physics_cpu"], 2),
        "physics_hz": cfg.sim.physics_hz,
        "control_hz": cfg.sim.control_hz,
        "solver_iterations": cfg.sim.solver_iterations,
        "sim_seconds": round(sim_s, 3),
        "wall_seconds": round(run["wall"], 3),
        "physics_step_us": round(1e6 * physics / steps, 1),
        "period_us": round(1e6 * run["wall"] / periods, 1),
        "shares": {k: round(v, 3) for k, v in shares.items()},
        "limited_by": LIMIT[engine].format(n=SERVOS.get(robot.name, robot.n_joints))
        if shares["physics"] > 0.5 else "per-period Python work",
        "target": TARGET[engine],
        "cpus": os.cpu_count(),
        "torso_x_m": round(distance, 3),
        "replay_identical": identical,
    }


def _print(r: dict) -> None:
    name = {"pybullet": "PyBullet", "mujoco": "MuJoCo"}[r["engine"]]
    robot = {"nao": "NAO", "icub": "iCub"}.get(r["model"], r["model"])
    print(f"{name} {robot} lockstep, {r['sim_seconds']:.1f} s sim at {r['physics_hz']:g} Hz "
          f"physics, {r['control_hz']:g} Hz commands")
    print(f"  lockstep  apply+step+sensors: {r['realtime_factor']:6.2f}x real time "
          f"(CPU {r['cpu_realtime_factor']:.2f}x), {r['period_us']:.0f} us per period")
    print(f"  baseline  same physics, bare engine steps: {r['baseline_realtime_factor']:6.2f}x "
          f"real time, {r['physics_step_us']:.0f} us per step")
    print("  time share: " + ", ".join(f"{k} {100 * v:.1f}%" for k, v in r["shares"].items()))
    if not r["replay_identical"]:
        print("  warning: the replay world diverged, the baseline is not the same physics")
    if "inproc" in r:
        i = r["inproc"]
        print(f"  inproc    crawld sim --link inproc: {i['realtime_factor']:6.2f}x real time "
              f"against its own bare physics {i['baseline_realtime_factor']:.2f}x: "
              f"{i['ratio_to_baseline']:.2f} of it ({i['period_us']:.0f} us per period, "
              f"physics {i['physics_us']:.0f} us, update p50 {i['update_us']:.0f} us)")
        if not i["replay_identical"]:
            print("  warning: the inproc replay diverged, its baseline is not the same physics")
    met = "met" if r["realtime_factor"] >= r["target"] else "not met"
    print(f"  limited by {r['limited_by']}; target {r['target']:g}x: {met}")


def main(args, cfg: Config) -> int:
    seconds = args.seconds if args.seconds is not None else 20.0
    if not (0 < seconds <= 3600):
        print(f"--seconds {seconds}: must be in (0, 3600]")
        return 1
    engine = getattr(args, "engine", "pybullet")
    if engine != "both":
        result = measure(engine, cfg, seconds) if cfg.robot.model == "nao" else \
            _one_beside_nao(engine, cfg, nao_config(args), seconds)
        result["inproc"] = inproc.measure(engine, cfg, seconds)
        _print(result)
        transport = getattr(args, "echo", "off")
        if transport != "off":
            f = result["echo_floor"] = echo_floor(engine, cfg, seconds, transport,
                                                  result["baseline_realtime_factor"])
            print(f"  echo floor  lockstep + bare zenoh {transport} round trip (p50 "
                  f"{f['rtt_us']['p50_us']:.0f} us, p99 {f['rtt_us']['p99_us']:.0f} us): "
                  f"{f['realtime_factor']:.2f}x real time, {f['ratio_to_baseline']:.2f} of the "
                  f"baseline; the round trip alone is {100 * f['transport_share']:.1f}% of it")
    else:  # side by side in this process, interleaved: the ratio is the figure
        runs = measure_both(cfg, seconds) if cfg.robot.model == "nao" else \
            beside_nao(("pybullet", "mujoco"), cfg, nao_config(args), seconds)
        for e in ("pybullet", "mujoco"):
            runs[e]["inproc"] = inproc.measure(e, cfg, seconds)
            _print(runs[e])
        ratio = runs["mujoco"]["realtime_factor"] / runs["pybullet"]["realtime_factor"]
        print(f"MuJoCo / PyBullet: {ratio:.2f}x")
        result = {**runs, "ratio_mujoco_pybullet": round(ratio, 2)}
    if cfg.robot.model != "nao":
        _print_beside_nao(result, cfg.robot.model)
    if args.json:
        print(json.dumps(result))
    return 0
