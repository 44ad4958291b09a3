"""`crawld bench sim`: lockstep real-time factor of the PyBullet NAO (bridges.simworld).

The measured run is what the lockstep bridge does per control period: apply a command, step
one period of physics, read the sensors. The command is an open-loop crawl (sinusoidal
shoulders and hips, elbow lift in swing) at 100 Hz, so the contacts are those of real use.
The baseline, in the same run, is a second world with the same seed fed the same commands
and stepped with bare p.stepSimulation calls timed alone: the world is deterministic, so that
is exactly the physics of the measured run without any of our per-period Python work.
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
# Open-loop crawl (crawl-findings.md amplitudes), so the contacts are those of real use:
# limb phases, stride frequency, ShoulderPitch/HipPitch rad per unit x, elbow lift in swing.
PHASES = {"LArm": 0.0, "RArm": math.pi, "LLeg": math.pi, "RLeg": 0.0}
STRIDE_HZ = 0.8
A_ARM, A_LEG, L_ELB = 0.15, 0.25, 0.9


def open_loop_crawl(periods: int, period: float, elbow_lift: float = L_ELB) -> np.ndarray:
    """periods × 26 targets: x = cos, y = sin of each limb's phase (y < 0 swing, the limb
    moving forward); pitch = posture − A·x, elbow bent by elbow_lift·max(0, −y) in swing."""
    out = np.tile(crawl_posture_vector(), (periods, 1))
    t = np.arange(periods) * period
    for limb, offset in PHASES.items():
        phase = 2 * math.pi * STRIDE_HZ * t + offset
        x, swing = np.cos(phase), np.maximum(0.0, -np.sin(phase))
        s = limb[0]
        if limb.endswith("Arm"):
            out[:, robot.INDEX[s + "ShoulderPitch"]] -= A_ARM * x
            elbow = robot.INDEX[s + "ElbowRoll"]  # bends negative on the left, positive right
            out[:, elbow] -= robot.MIRROR[elbow] * elbow_lift * swing
        else:
            out[:, robot.INDEX[s + "HipPitch"]] -= A_LEG * x
    return robot.clip_to_limits(out)


def _interleaved(measured: SimWorld, replay: SimWorld, commands: np.ndarray, period: float) -> dict:
    """Per period: the measured world does apply + step + sensors, the replay world (same seed,
    so the same physics) does apply + bare stepSimulation, timed alone. Interleaving them
    exposes both to the same load from other processes on the box."""
    one = np.ones(robot.N_JOINTS)
    c, n = replay.client, round(period * replay.cfg.sim.physics_hz)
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
            for _ in range(n):
                p.stepSimulation(physicsClientId=c)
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


def main(args, cfg: Config) -> int:
    seconds = args.seconds if args.seconds is not None else 20.0
    if not (0 < seconds <= 3600):
        print(f"--seconds {seconds}: must be in (0, 3600]")
        return 1
    period = 1.0 / cfg.sim.control_hz
    periods = round(seconds / period)
    commands = open_loop_crawl(periods, period)
    measured, replay = SimWorld(cfg), SimWorld(cfg)
    try:
        run = _interleaved(measured, replay, commands, period)
        distance = float(measured.torso_pose()[0][0])
        # the baseline is only the same physics if both worlds ended bit-identical
        identical = (p.getBasePositionAndOrientation(measured.body, physicsClientId=measured.client)
                     == p.getBasePositionAndOrientation(replay.body, physicsClientId=replay.client))
    finally:
        measured.close()
        replay.close()

    sim_s = periods * period
    steps = periods * round(period * cfg.sim.physics_hz)
    physics = run["physics"]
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
        "baseline_cpu_realtime_factor": round(sim_s / run["physics_cpu"], 2),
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
        "replay_identical": identical,
    }
    print(f"PyBullet NAO lockstep, {sim_s:.1f} s sim at {cfg.sim.physics_hz:g} Hz physics, "
          f"{cfg.sim.control_hz:g} Hz commands, {cfg.sim.solver_iterations} solver iterations")
    print(f"  lockstep  apply+step+sensors: {rtf:6.2f}x real time (CPU {cpu_rtf:.2f}x), "
          f"{result['period_us']:.0f} us per period")
    print(f"  baseline  same physics, bare stepSimulation: {base_rtf:6.2f}x real time, "
          f"{step_us:.0f} us per step")
    print("  time share: " + ", ".join(f"{k} {100 * v:.1f}%" for k, v in shares.items()))
    if not identical:
        print("  warning: the replay world diverged, the baseline is not the same physics")
    print(f"  limited by {limit}; target {TARGET:g}x: {'met' if rtf >= TARGET else 'not met'}")
    if args.json:
        print(json.dumps(result))
    return 0
