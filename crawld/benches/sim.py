"""`crawld bench sim`: lockstep real-time factor of the PyBullet NAO (bridges.simworld).

The measured run is what the lockstep bridge does per control period: apply a command, step
one period of physics, read the sensors; the command is a crawl-like sinusoid on the shoulders
and hips at 100 Hz. The baseline, in the same process, replays the same commands on the reset
world with bare p.stepSimulation calls timed alone: the world is deterministic, so that is the
physics of the measured run exactly, without any of our per-period Python work.
"""

from __future__ import annotations

import gc
import json
import math
import os
import time

import numpy as np
import pybullet as p

from bridges.simworld import SimWorld, crawl_posture_vector
from crawld import robot
from crawld.config import Config

TARGET = 20.0  # DESIGN.md: PyBullet NAO lockstep ≥ 20× real time
STRIDE_HZ = 0.6  # crawl-findings: stance frequency
SWINGS = {"LShoulderPitch": 0.15, "RShoulderPitch": -0.15, "LHipPitch": -0.25, "RHipPitch": 0.25}


def _commands(periods: int, period: float) -> np.ndarray:
    """periods × 26 targets: diagonal limb pairs in phase, the crawl's stride amplitudes."""
    base = crawl_posture_vector()
    t = np.arange(periods) * period
    out = np.tile(base, (periods, 1))
    for name, amp in SWINGS.items():
        out[:, robot.INDEX[name]] += amp * np.sin(2 * math.pi * STRIDE_HZ * t)
    return out


def _lockstep(world: SimWorld, commands: np.ndarray, period: float) -> dict:
    one = np.ones(robot.N_JOINTS)
    spent = {"apply": 0.0, "step": 0.0, "sensors": 0.0}
    clock = time.perf_counter
    gc.collect()
    gc.disable()
    try:
        wall0, cpu0 = clock(), time.process_time()
        for q in commands:
            t0 = clock()
            world.apply(q, one)
            t1 = clock()
            world.step(period)
            t2 = clock()
            world.sensors()
            t3 = clock()
            spent["apply"] += t1 - t0
            spent["step"] += t2 - t1
            spent["sensors"] += t3 - t2
        wall, cpu = clock() - wall0, time.process_time() - cpu0
    finally:
        gc.enable()
    return {"wall": wall, "cpu": cpu, **spent}


def _physics_only(world: SimWorld, commands: np.ndarray, period: float) -> float:
    """Seconds inside stepSimulation when replaying `commands` (apply untimed, no sensors)."""
    one = np.ones(robot.N_JOINTS)
    c, n = world.client, round(period * world.cfg.sim.physics_hz)
    clock, spent = time.perf_counter, 0.0
    gc.collect()
    gc.disable()
    try:
        for q in commands:
            world.apply(q, one)
            t0 = clock()
            for _ in range(n):
                p.stepSimulation(physicsClientId=c)
            spent += clock() - t0
    finally:
        gc.enable()
    return spent


def main(args, cfg: Config) -> int:
    seconds = args.seconds if args.seconds is not None else 20.0
    if not (0 < seconds <= 3600):
        print(f"--seconds {seconds}: must be in (0, 3600]")
        return 1
    period = 1.0 / cfg.sim.control_hz
    periods = round(seconds / period)
    commands = _commands(periods, period)
    world = SimWorld(cfg)
    try:
        run = _lockstep(world, commands, period)
        distance = float(world.torso_pose()[0][0])
        world.reset()
        physics = _physics_only(world, commands, period)
    finally:
        world.close()

    sim_s = periods * period
    steps = periods * round(period * cfg.sim.physics_hz)
    rtf, cpu_rtf, base_rtf = sim_s / run["wall"], sim_s / run["cpu"], sim_s / physics
    step_us = 1e6 * physics / steps
    shares = {
        "physics": physics / run["wall"],
        "step_python": max(0.0, run["step"] - physics) / run["wall"],
        "apply": run["apply"] / run["wall"],
        "sensors": run["sensors"] / run["wall"],
    }
    shares["loop"] = max(0.0, 1.0 - sum(shares.values()))
    limit = ("PyBullet stepSimulation (24 joint-motor rows + contacts per step)"
             if shares["physics"] > 0.5 else "per-period Python work")
    result = {
        "realtime_factor": round(rtf, 2),
        "baseline_realtime_factor": round(base_rtf, 2),
        "cpu_realtime_factor": round(cpu_rtf, 2),
        "physics_hz": cfg.sim.physics_hz,
        "control_hz": cfg.sim.control_hz,
        "solver_iterations": cfg.sim.solver_iterations,
        "sim_seconds": round(sim_s, 3),
        "wall_seconds": round(run["wall"], 3),
        "physics_step_us": round(step_us, 1),
        "period_us": round(1e6 * run["wall"] / periods, 1),
        "shares": {k: round(v, 3) for k, v in shares.items()},
        "limited_by": limit,
        "target": TARGET,
        "cpus": os.cpu_count(),
        "torso_x_m": round(distance, 3),
    }
    print(f"PyBullet NAO lockstep, {sim_s:.1f} s sim at {cfg.sim.physics_hz:g} Hz physics, "
          f"{cfg.sim.control_hz:g} Hz commands, {cfg.sim.solver_iterations} solver iterations")
    print(f"  lockstep  apply+step+sensors: {rtf:6.2f}x real time (CPU {cpu_rtf:.2f}x), "
          f"{result['period_us']:.0f} us per period")
    print(f"  baseline  same physics, bare stepSimulation: {base_rtf:6.2f}x real time, "
          f"{step_us:.0f} us per step")
    print("  time share: " + ", ".join(f"{k} {100 * v:.1f}%" for k, v in shares.items()))
    print(f"  limited by {limit}; target {TARGET:g}x: {'met' if rtf >= TARGET else 'not met'}")
    if args.json:
        print(json.dumps(result))
    return 0
