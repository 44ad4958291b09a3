"""`crawld bench cpg`: µs per 10 ms control tick (10 RK4 sub-steps of 4 cells with eq 7
feedback) for the numba kernel of crawld.core.cpg, against a plain-Python RK4 of the same maths
measured in the same run. Both start from the same state; their agreement is printed too."""

from __future__ import annotations

import gc
import json
import math
import os
import time

import numpy as np

from crawld.config import Config, CpgConfig, FeedbackConfig
from crawld.core.cpg import OPP, Cpg

PERIOD = 0.01  # the daemon's default 100 Hz tick
TARGET_US = 20.0  # DESIGN.md: tick compute ≤ 20 µs median


class PlainCpg:
    """Baseline: eq 4–7 and RK4 exactly as crawld.core.cpg.integrate, in plain Python floats."""

    def __init__(self, cpg: CpgConfig, fb: FeedbackConfig, x, y, kx, ky):
        # Parameters as plain floats: attribute access on the pydantic models would be slower.
        self.a, self.b, self.c, self.mu, self.dt = cpg.a, cpg.b, cpg.c, cpg.mu, cpg.dt
        self.omega_stance, self.omega_swing = cpg.omega_stance, cpg.omega_swing
        self.F, self.fast, self.stop, self.stop_x = fb.F, fb.fast, fb.stop, fb.stop_x
        self.x, self.y = [float(v) for v in x], [float(v) for v in y]
        self.kx, self.ky = kx.tolist(), ky.tolist()
        self.opp = OPP.tolist()

    def _deriv(self, x, y, f1, hold, ws, wsw):
        a, b, c, mu, n = self.a, self.b, self.c, self.mu, len(x)
        dx, dy = [0.0] * n, [0.0] * n
        for i in range(n):
            g = mu - (x[i] * x[i] + y[i] * y[i])
            th = math.tanh(0.5 * c * y[i])
            w = 0.5 * (ws * (1.0 + th) + wsw * (1.0 - th))
            if hold[i]:
                dx[i] = 0.0 if self.stop_x else a * g * x[i] - w * y[i]
            else:
                dx[i] = a * g * x[i] - w * y[i] + f1[i]
                kxi, kyi, s = self.kx[i], self.ky[i], 0.0
                for j in range(n):
                    s += kyi[j] * y[j] + kxi[j] * x[j]
                dy[i] = b * g * y[i] + w * x[i] + s
        return dx, dy

    def advance(self, period: float, speed: float = 1.0) -> None:
        dt, ws, wsw = self.dt, speed * self.omega_stance, speed * self.omega_swing
        F, fast, stop, opp = self.F, self.fast, self.stop, self.opp
        x, y, n = self.x, self.y, len(self.x)
        for _ in range(int(round(period / dt))):
            f1 = [F if (fast and y[i] < 0 and x[i] < 0) else 0.0 for i in range(n)]
            hold = [stop and y[i] >= 0 and y[opp[i]] < 0 for i in range(n)]
            k1x, k1y = self._deriv(x, y, f1, hold, ws, wsw)
            k2x, k2y = self._deriv([x[i] + 0.5 * dt * k1x[i] for i in range(n)],
                                   [y[i] + 0.5 * dt * k1y[i] for i in range(n)], f1, hold, ws, wsw)
            k3x, k3y = self._deriv([x[i] + 0.5 * dt * k2x[i] for i in range(n)],
                                   [y[i] + 0.5 * dt * k2y[i] for i in range(n)], f1, hold, ws, wsw)
            k4x, k4y = self._deriv([x[i] + dt * k3x[i] for i in range(n)],
                                   [y[i] + dt * k3y[i] for i in range(n)], f1, hold, ws, wsw)
            x = [x[i] + dt / 6.0 * (k1x[i] + 2 * k2x[i] + 2 * k3x[i] + k4x[i]) for i in range(n)]
            y = [y[i] + dt / 6.0 * (k1y[i] + 2 * k2y[i] + 2 * k3y[i] + k4y[i]) for i in range(n)]
        self.x, self.y = x, y


def _time_ticks(advance, ticks: int) -> np.ndarray:
    """µs of each of `ticks` calls, GC off (the daemon freezes the GC in its loop too)."""
    out = np.empty(ticks)
    gc.collect()
    gc.disable()
    try:
        for i in range(ticks):
            t0 = time.perf_counter_ns()
            advance(PERIOD)
            out[i] = (time.perf_counter_ns() - t0) / 1000.0
    finally:
        gc.enable()
    return out


def _stats(us: np.ndarray) -> dict:
    return {"p50": float(np.median(us)), "p99": float(np.percentile(us, 99)), "max": float(us.max())}


def main(args, cfg: Config) -> int:
    seconds = args.seconds if args.seconds is not None else 100.0
    if not (math.isfinite(seconds) and 1 <= seconds <= 100000):
        print(f"crawld bench cpg: --seconds = {seconds}: allowed: 1 <= seconds <= 100000 (CPG time)")
        return 1
    ticks = int(round(seconds / PERIOD))
    base_ticks = min(ticks, 2000)  # the baseline is ~15× slower; 2000 ticks give a stable median
    rng = np.random.default_rng(0)

    t0 = time.perf_counter()
    net = Cpg(cfg.cpg, cfg.feedback, rng=rng)  # loads (or compiles) the numba kernel
    init_s = time.perf_counter() - t0
    plain = PlainCpg(cfg.cpg, cfg.feedback, net.x, net.y, *net.coupling)

    # Same maths: run both 5 s from the same state and compare.
    for _ in range(500):
        net.advance(PERIOD)
        plain.advance(PERIOD)
    agree = float(max(np.abs(net.x - plain.x).max(), np.abs(net.y - plain.y).max()))

    _time_ticks(net.advance, 200)  # warm caches
    fast = _time_ticks(net.advance, ticks)
    base = _time_ticks(plain.advance, base_ticks)
    res = {
        "tick_us": _stats(fast),
        "baseline_tick_us": _stats(base),
        "ratio": float(np.median(base) / np.median(fast)),
        "target_us": TARGET_US,
        "meets_target": bool(np.median(fast) <= TARGET_US),
        "ticks": ticks,
        "baseline_ticks": base_ticks,
        "substeps": int(round(PERIOD / cfg.cpg.dt)),
        "feedback": {"fast": cfg.feedback.fast, "stop": cfg.feedback.stop},
        "max_abs_diff_vs_baseline": agree,
        "init_s": init_s,
        "loadavg": list(os.getloadavg()),
    }
    print(f"CPG tick ({res['substeps']} RK4 sub-steps, 4 cells, feedback "
          f"fast={cfg.feedback.fast} stop={cfg.feedback.stop}), {ticks} ticks")
    print(f"numba kernel   p50 {res['tick_us']['p50']:8.2f} µs  p99 {res['tick_us']['p99']:8.2f} µs")
    print(f"plain Python   p50 {res['baseline_tick_us']['p50']:8.2f} µs  "
          f"p99 {res['baseline_tick_us']['p99']:8.2f} µs  ({base_ticks} ticks)")
    print(f"ratio {res['ratio']:.1f}×, target p50 ≤ {TARGET_US:g} µs: "
          f"{'met' if res['meets_target'] else 'NOT met'}; kernel vs baseline after 5 s: "
          f"max |Δ| = {agree:.1e}; Cpg() took {init_s * 1000:.0f} ms; "
          f"load {' '.join(f'{v:.2f}' for v in res['loadavg'])}")
    if args.json:
        print(json.dumps(res))
    return 0
