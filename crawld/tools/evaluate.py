"""Fast in-process evaluation of the crawl: a sim World (either engine) + Controller in one lockstep
loop.

The same control path as `crawld sim` minus zenoh: each tick the world's sensor sample and the
controller's command go through the bridge protocol's float32 codec, exactly as on the wire,
and the command is applied for one control period of physics. Same seed, same result as
`crawld sim --seed N` (a test checks it), at a fraction of the cost — for tuning and sweeps.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from crawld.core import phase, stability
from crawld.link import protocol
from crawld.telemetry import summary
from crawld.config import Config
from crawld.daemon.controller import Controller


@dataclass
class Run:
    """Per-tick record of one run (N ticks) and its summary (the `crawld sim --json` fields
    that do not concern the zenoh loop)."""

    t: np.ndarray  # (N,) sim time, s
    pose: np.ndarray  # (N, 7) torso x, y, z, qx, qy, qz, qw
    imu: np.ndarray  # (N, 3) roll, pitch, yaw, rad
    x: np.ndarray  # (N, 4) CPG x after the tick
    y: np.ndarray  # (N, 4) CPG y after the tick
    q: np.ndarray  # (N, 26) measured joints
    q_cmd: np.ndarray  # (N, 26) commanded joints
    summary: dict

    def limit_cycle(self, skip_s: float = 10.0) -> dict:
        """Torso pitch/roll limit cycle (crawld.core.stability), cut at LArm's swing onsets."""
        return stability.limit_cycle(self.t, self.imu[:, 1], self.imu[:, 0],
                                     onsets=phase.swing_onsets(self.t, self.y[:, 0]),
                                     skip_s=skip_s)


def run(cfg: Config, seconds: float, seed: int | None = None, speed: float | None = None,
        turn: float | None = None, gait: str | None = None, world=None,
        engine: str = "pybullet") -> Run:
    """Lockstep run of `seconds` from the first control tick, commands given on that tick as
    `crawld sim` does (speed, turn, gait, then start). `world`: a World to reuse (reset to
    `seed` here); otherwise one of `engine` is made and closed."""
    from bridges.sim import make_world

    seed = cfg.sim.seed if seed is None else seed
    own = world is None
    world = make_world(engine, cfg, seed) if own else world
    if not own:
        world.reset(seed)
    try:
        return _loop(cfg, world, seconds, seed, speed, turn, gait)
    finally:
        if own:
            world.close()


def _loop(cfg: Config, world, seconds, seed, speed, turn, gait) -> Run:
    ctl = Controller(cfg, np.random.default_rng(seed))
    period = 1.0 / cfg.loop.rate_hz
    n = int(round(seconds * cfg.loop.rate_hz))
    t, pose, imu = np.zeros(n), np.zeros((n, 7)), np.zeros((n, 3))
    xs, ys = np.zeros((n, 4)), np.zeros((n, 4))
    qm, qc = np.zeros((n, ctl.robot.n_joints)), np.zeros((n, ctl.robot.n_joints))
    fell, nj = False, ctl.robot.n_joints
    wall0 = time.perf_counter()
    for i in range(n):
        s = world.sensors()
        s.seq = i + 1
        s = protocol.decode_sensor(protocol.encode_sensor(s), nj)  # float32 on the wire
        q, stiff = ctl.update(s, period)
        if i == 0:
            for field, value in (("speed", speed), ("turn", turn), ("gait", gait),
                                 ("mode", "start")):
                if value is not None:
                    ctl.command(field, value)
        c = protocol.decode_command(protocol.encode_command(
            protocol.Command(seq=i + 1, stamp_ns=0, ack=s.seq, q=q, stiffness=stiff)), nj)
        world.apply(c.q, c.stiffness, c.speed_limit)
        world.step(period)
        t[i], pose[i], imu[i] = s.sim_time, s.pose, s.imu_angle
        xs[i], ys[i], qm[i], qc[i] = ctl.cpg.x, ctl.cpg.y, s.q, q
        fell |= ctl.fault == "fallen"
    wall = time.perf_counter() - wall0
    out = {"sim_seconds": round(n * period, 4)}
    out.update(summary.summarize(t, pose, imu[:, 0], ys))
    out["fell"] = bool(fell)
    out["yaw_rate_cmd_dps"] = ctl.snapshot()["yaw_rate_cmd_dps"]
    out["realtime_factor"] = round(n * period / wall, 3) if wall > 0 else None
    out["seed"] = seed
    return Run(t, pose, imu, xs, ys, qm, qc, out)
