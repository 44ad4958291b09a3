"""The in-process lockstep against its own bare physics, in the same run (`crawld bench sim`'s
`inproc` figures).

The measured run is `crawld sim --link inproc` itself (crawld.tools.simrun.run_sim: the
daemon's tick, the protocol's bytes, SimBridge, the World) on the default crawl. A daemon hook
replays each command, as the wire rounds it (float32), on a second world of the same seed with
bare engine steps (World.physics), timed alone: the world is deterministic, so that is exactly
the physics of the measured run without any of our per-period work. The hook's own time is
taken off the measured run's wall time; the replay is checked against the measured samples'
torso pose as it goes.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bridges.sim.bridge import make_world
from crawld.config import Config

CHECK_EVERY = 50  # ticks between comparisons of the replay's pose with the measured sample's


class _Replay:
    """The daemon on_tick hook: this tick's command on the replay world, then bare steps."""

    def __init__(self, engine: str, cfg: Config, seed: int):
        self.world = make_world(engine, cfg, seed)
        self.period = 1.0 / cfg.sim.control_hz
        self.n = round(self.period * cfg.sim.physics_hz)
        self.physics = self.spent = 0.0  # s: bare steps alone; the whole hook
        self.ticks, self.identical = 0, True

    def __call__(self, d, s, q, stiffness) -> None:
        t0 = time.perf_counter()
        if self.ticks % CHECK_EVERY == 0:  # the sample answers the replay's state as it is now
            pos, orn = self.world.base_pose()  # torso_pose is step()'s, not physics()'s
            pose = np.concatenate([pos, orn]).astype("<f4").astype(float)
            self.identical &= bool(np.array_equal(pose, s.pose))
        # the bridge applies what the wire carries: float32, full stiffness in lockstep
        self.world.apply(q.astype("<f4").astype(float), stiffness.astype("<f4").astype(float))
        self.world.drive(self.period)
        t1 = time.perf_counter()
        self.world.physics(self.n)
        t2 = time.perf_counter()
        self.ticks += 1
        self.physics += t2 - t1
        self.spent += t2 - t0


def measure(engine: str, cfg: Config, seconds: float) -> dict:
    """`crawld sim --link inproc --seconds S` on `engine` and its bare physics: both factors
    and their ratio (the issue's target: ≥ 0.85)."""
    from crawld.tools.simrun import run_sim

    seed = cfg.sim.seed
    args = argparse.Namespace(seconds=seconds, seed=seed, rerun="off", engine=engine,
                              link="inproc")
    replay = _Replay(engine, cfg, seed)
    try:
        out = run_sim(args, cfg, on_tick=[replay])
    finally:
        replay.world.close()
    sim_s = out["sim_seconds"]
    wall = sim_s / out["realtime_factor"] - replay.spent  # the run without the replay hook
    rtf, base = sim_s / wall, sim_s / replay.physics
    parts = out["loop"]["parts_us"]
    return {
        "realtime_factor": round(rtf, 2),
        "baseline_realtime_factor": round(base, 2),
        "ratio_to_baseline": round(rtf / base, 3),
        "period_us": round(1e6 * wall / replay.ticks, 1),
        "physics_us": round(1e6 * replay.physics / replay.ticks, 1),
        # the daemon's tick, p50 (the replay hook falls in `after`: left out)
        "update_us": parts["update"]["p50"],
        "encode_us": parts["encode"]["p50"],
        "replay_identical": replay.identical,
        "distance_m": out["distance_m"],
    }
