"""Fast in-process evaluation of the crawl, for tuning and sweeps: `crawld sim --link inproc`
(crawld.link.inproc: the daemon's own tick path and the bridge's World in one process, the
protocol's bytes between them) with every tick's arrays kept. Same seed, same summary as
`crawld sim --seed N` over zenoh (tests/test_inproc_link.py), at the engine's speed.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from crawld.core import phase, stability
from crawld.config import Config

# Shortest run whose summary scores a gait: the posture and the CPG's start take about 2 s, and
# the steady speed is the second half's (3 s: −0.010 m/s, 6 s: 0.100, 10 s: 0.118, steady
# 0.123), so a shorter run scores every gait about 0 and ranks nothing.
MIN_SCORED_S = 5.0


@dataclass
class Run:
    """Per-tick record of one run (N ticks) and its summary (`crawld sim --json`'s)."""

    t: np.ndarray  # (N,) sim time, s
    pose: np.ndarray  # (N, 7) torso x, y, z, qx, qy, qz, qw
    imu: np.ndarray  # (N, 3) roll, pitch, yaw, rad
    x: np.ndarray  # (N, 4) CPG x after the tick
    y: np.ndarray  # (N, 4) CPG y after the tick
    q: np.ndarray  # (N, 26) measured joints
    q_cmd: np.ndarray  # (N, 26) commanded joints
    summary: dict

    def head(self, seconds: float) -> Run:
        """Its first `seconds`, as a run of that length would be: the arrays cut there and the
        summary of its checkpoint there (made with checkpoints=seconds; lockstep runs are
        deterministic, so the longer run's start is the shorter run)."""
        cut = [c for c in self.summary.get("checkpoints", ())
               if abs(c["sim_seconds"] - seconds) < 1e-6]
        if not cut:
            raise ValueError(f"no checkpoint at {seconds} s: run with checkpoints={seconds}")
        half = (self.t[1] - self.t[0]) / 2  # the tick at `seconds` is the first left out
        n = int(np.searchsorted(self.t, self.t[0] + seconds - half))
        return Run(self.t[:n], self.pose[:n], self.imu[:n], self.x[:n], self.y[:n], self.q[:n],
                   self.q_cmd[:n], cut[0])

    def limit_cycle(self, skip_s: float = 10.0) -> dict:
        """Torso pitch/roll limit cycle (crawld.core.stability), cut at LArm's swing onsets."""
        return stability.limit_cycle(self.t, self.imu[:, 1], self.imu[:, 0],
                                     onsets=phase.swing_onsets(self.t, self.y[:, 0]),
                                     skip_s=skip_s)


class _Arrays:
    """A daemon on_tick hook: each tick's sample, CPG state and command (preallocated)."""

    def __init__(self, n: int, n_joints: int):
        self.i = 0
        self.t, self.pose, self.imu = np.zeros(n), np.zeros((n, 7)), np.zeros((n, 3))
        self.x, self.y = np.zeros((n, 4)), np.zeros((n, 4))
        self.q, self.q_cmd = np.zeros((n, n_joints)), np.zeros((n, n_joints))

    def __call__(self, d, s, q, stiffness) -> None:
        i = self.i
        if i < len(self.t):
            self.t[i], self.pose[i], self.imu[i] = s.sim_time, s.pose, s.imu_angle
            self.x[i], self.y[i], self.q[i], self.q_cmd[i] = d.ctl.cpg.x, d.ctl.cpg.y, s.q, q
            self.i += 1


def run(cfg: Config, seconds: float, seed: int | None = None, speed: float | None = None,
        turn: float | None = None, gait: str | None = None, engine: str = "pybullet",
        checkpoints: float | None = None, on_tick=()) -> Run:
    """Lockstep run of `seconds` from the first control tick, commands given on that tick as
    `crawld sim` does (speed, turn, gait, then start), on the in-process link. checkpoints and
    on_tick as `crawld sim --checkpoints S` and run_sim's hooks (daemon, sample, q, stiffness)."""
    from crawld import robots
    from crawld.tools.simrun import run_sim

    args = argparse.Namespace(seconds=seconds, seed=seed, speed=speed, turn=turn, gait=gait,
                              rerun="off", engine=engine, link="inproc", checkpoints=checkpoints)
    n = int(round(seconds * cfg.loop.rate_hz))
    rec = _Arrays(n, robots.get(cfg.robot.model).n_joints)
    out = run_sim(args, cfg, on_tick=[rec, *on_tick])
    k = rec.i
    return Run(rec.t[:k], rec.pose[:k], rec.imu[:k], rec.x[:k], rec.y[:k], rec.q[:k],
               rec.q_cmd[:k], out)
