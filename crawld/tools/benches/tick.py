"""`crawld bench tick`: µs per crawling control tick, `Controller.update` as the daemon calls it
(heading estimate, fall check, steering, measured x, CPG, extended map, limits), against the
same tick through the readable functions (crawld.core.extended, crawld.core.safety, crawld.core.heading in
NumPy: what the controller ran before crawld.core.tick) measured in the same run.

The robot is synthetic: it reaches each target exactly, with a noisy gyro and a lurching
torso, so every part of the tick has work to do. Both paths start from the same state and are
driven with the same samples; their largest difference is printed. Both are timed back to back
and again after a short sleep before each tick (the daemon's loop waits between ticks)."""

from __future__ import annotations

import gc
import json
import math
import os
import sys
import time

import numpy as np

from crawld.core import extended, heading, safety
from crawld.robots import NAO as robot
from crawld.config import Config
from crawld.daemon.controller import Controller
from crawld.link.protocol import Sensor

TARGET_P50_US, TARGET_P99_US = 20.0, 60.0  # issue 14: the whole tick


class Robot:
    """Sensor samples of a robot that follows its targets; gyro and torso angles wobble."""

    def __init__(self, period: float, seed: int = 0):
        self.period, self.k = period, 0
        self.noise = np.random.default_rng(seed).normal(0.0, 0.002, (1 << 16, 3))

    def sample(self, q: np.ndarray) -> Sensor:
        self.k += 1
        t, n = self.k * self.period, robot.n_joints
        return Sensor(seq=self.k, stamp_ns=0, sim_time=t, ack=self.k - 1, q=q.copy(),
                      dq=np.zeros(n), stiffness=np.ones(n),
                      imu_angle=np.array([0.05 * math.sin(5 * t), 1.0 + 0.03 * math.cos(5 * t),
                                          0.0]),
                      gyro=np.array([0.2 * math.cos(5 * t), 0.0, 0.05 * math.sin(2.5 * t)])
                      + self.noise[self.k % len(self.noise)],
                      acc=np.array([0.0, 0.0, 9.81]), contacts=0b1111)


def readable_estimate(est: heading.HeadingEstimator, gyro, imu_angle, window_s: float) -> None:
    """HeadingEstimator.update (not still) as it was in NumPy, on est's own state."""
    dt = est.dt
    prev = est._angle if est._angle is not None else imu_angle
    h = heading.heading_step(est.heading, prev, gyro - est.bias, dt)
    est._angle = np.array(imu_angle, dtype=float)
    est.rate, est.heading = (h - est.heading) / dt, h
    ring = est._ring
    est._i = (est._i + 1) % len(ring)
    ring[est._i] = h
    est._filled = min(est._filled + 1, len(ring))
    n = max(1, min(int(round(window_s / dt)), est._filled - 1))
    est.window_s = n * dt
    back = ring[(est._i - n) % len(ring)]
    est.rate_mean = (h - back) / est.window_s if est._filled > 1 else 0.0
    est.heading_mean = heading.window_mean(ring, est._i, n)


def readable_update(c: Controller, s: Sensor, dt: float):
    """Controller.update's crawling tick through the readable functions, in the same order."""
    cfg = c.cfg
    c.last_sensor = s
    c._t_mode += dt
    readable_estimate(c.estimator, s.gyro, s.imu_angle, c._window(dt))
    if safety.fallen(s.imu_angle, cfg.safety) or s.contact("Torso") or s.contact("Head"):
        c.set_fault("fallen")
    c._ramps(dt)
    ones = np.ones(robot.n_joints)
    al, ar, stride, sweep = c._steer(dt)
    x_meas = (extended.measured_x(robot, s.q, c.posture, cfg.extended, stride)
              if cfg.feedback.measured else None)
    if c.speed > 0:
        c.cpg.advance(dt, c.speed, x_meas)
    q = extended.joint_targets(robot, c.cpg.x, c.cpg.y, c.posture, cfg.extended,
                               cfg.cpg.omega_swing * max(c.speed, 1e-3), cfg.cpg.mu, al, ar,
                               stride, sweep)
    q = c.posture + c.engage * (q - c.posture)
    q = safety.limit(robot, q, c.q_cmd, safety.slew_step(robot, dt, cfg.safety.slew_scale))
    c.q_cmd, c.stiff_cmd = q, np.clip(ones, 0.0, 1.0)
    return c.q_cmd, c.stiff_cmd


def crawling(cfg: Config, seed: int = 1) -> tuple[Controller, Robot, Sensor]:
    """A controller 2 s into the crawl (posture reached and held, engage ramped up)."""
    period = 1.0 / cfg.loop.rate_hz
    c, rob = Controller(cfg, np.random.default_rng(seed)), Robot(period)
    s = rob.sample(robot.crawl())
    c.update(s, period)
    c.command("mode", "start")
    # this robot's gyro wobbles, so the posture waits out its 3 × calibrate_s before the crawl
    for _ in range(int(round((cfg.daemon.posture_s + 3 * cfg.imu.calibrate_s + 2.0) / period))):
        q, _ = c.update(s, period)
        s = rob.sample(q)
    if c.mode != "crawling":
        raise RuntimeError(f"bench tick: the controller is {c.mode!r}, not crawling")
    return c, rob, s


COLD_TICKS, COLD_GAP_S = 500, 0.005


def _time(update, c: Controller, rob: Robot, s: Sensor, ticks: int, gap_s: float = 0.0):
    """µs of each of `ticks` calls, GC off as in the daemon's loop (sample making not timed).
    gap_s > 0 sleeps that long before each tick, as the daemon's loop waits for its sample or
    deadline: on a busy machine other processes run meanwhile and the tick starts cold."""
    period, out = 1.0 / c.cfg.loop.rate_hz, np.empty(ticks)
    gc.collect()
    gc.disable()
    try:
        for i in range(ticks):
            if gap_s:
                time.sleep(gap_s)
            t0 = time.perf_counter_ns()
            q, _ = update(c, s, period)
            out[i] = (time.perf_counter_ns() - t0) / 1000.0
            s = rob.sample(q)
    finally:
        gc.enable()
    return out


def _cpg_only(c: Controller, s: Sensor, dt: float):
    c.cpg.advance(dt, c.speed, c._x_meas)
    return c.q_cmd, c.stiff_cmd


def agreement(cfg: Config, ticks: int = 1000) -> dict:
    """Both paths from the same state with the same samples: their largest differences."""
    period = 1.0 / cfg.loop.rate_hz
    (a, rob_a, sa), (b, rob_b, sb) = crawling(cfg), crawling(cfg)
    dq = dh = 0.0
    for _ in range(ticks):
        qa, _ = a.update(sa, period)
        qb, _ = readable_update(b, sb, period)
        dq = max(dq, float(np.abs(qa - qb).max()))
        dh = max(dh, abs(a.estimator.heading_mean - b.estimator.heading_mean))
        sa, sb = rob_a.sample(qa), rob_b.sample(qb)
    return {"q_rad": dq, "heading_mean_rad": dh,
            "cpg_xy": float(max(np.abs(a.cpg.x - b.cpg.x).max(), np.abs(a.cpg.y - b.cpg.y).max()))}


def _stats(us: np.ndarray) -> dict:
    return {"p50": round(float(np.median(us)), 2), "p99": round(float(np.percentile(us, 99)), 2),
            "max": round(float(us.max()), 2)}


def main(args, cfg: Config) -> int:
    seconds = args.seconds if args.seconds is not None else 60.0
    if not (math.isfinite(seconds) and 1 <= seconds <= 3600):
        print(f"crawld bench tick: --seconds = {seconds}: allowed: 1 <= seconds <= 3600 "
              "(control time)", file=sys.stderr)
        return 1
    ticks = int(round(seconds * cfg.loop.rate_hz))
    base_ticks = min(ticks, 2000)  # the baseline is ~10× slower; 2000 ticks give a stable median
    agree = agreement(cfg)
    c, rob, s = crawling(cfg)
    _time(Controller.update, c, rob, s, 200)  # warm caches
    fast = _time(Controller.update, c, rob, rob.sample(c.q_cmd), ticks)
    cold_ticks = min(ticks, COLD_TICKS)
    cold = _time(Controller.update, c, rob, rob.sample(c.q_cmd), cold_ticks, COLD_GAP_S)
    cpg = _time(_cpg_only, c, rob, s, ticks)  # the floor: the part crawld.core.cpg already compiled
    c, rob, s = crawling(cfg)
    _time(readable_update, c, rob, s, 200)
    base = _time(readable_update, c, rob, rob.sample(c.q_cmd), base_ticks)
    base_cold = _time(readable_update, c, rob, rob.sample(c.q_cmd), cold_ticks, COLD_GAP_S)
    res = {
        "tick_us": _stats(fast),
        "baseline_tick_us": _stats(base),
        "cold_tick_us": _stats(cold),
        "baseline_cold_tick_us": _stats(base_cold),
        "cold_gap_s": COLD_GAP_S,
        "cold_ticks": cold_ticks,
        "cpg_advance_us": _stats(cpg),
        "ratio": round(float(np.median(base) / np.median(fast)), 2),
        "target_us": {"p50": TARGET_P50_US, "p99": TARGET_P99_US},
        "meets_target": bool(np.median(fast) <= TARGET_P50_US
                             and np.percentile(fast, 99) <= TARGET_P99_US),
        "ticks": ticks,
        "baseline_ticks": base_ticks,
        "max_abs_diff_vs_baseline": agree,
        "loadavg": [round(v, 2) for v in os.getloadavg()],
    }
    print(f"crawling tick (Controller.update: estimator, fall check, steering, measured x, CPG, "
          f"map, limits), {ticks} ticks at {cfg.loop.rate_hz:g} Hz")
    print(f"kernels        p50 {res['tick_us']['p50']:8.2f} µs  p99 {res['tick_us']['p99']:8.2f} µs")
    print(f"  of which CPG p50 {res['cpg_advance_us']['p50']:8.2f} µs  "
          f"p99 {res['cpg_advance_us']['p99']:8.2f} µs  (Cpg.advance alone)")
    print(f"readable numpy p50 {res['baseline_tick_us']['p50']:8.2f} µs  "
          f"p99 {res['baseline_tick_us']['p99']:8.2f} µs  ({base_ticks} ticks)")
    print(f"after {COLD_GAP_S * 1000:g} ms asleep ({cold_ticks} ticks each, as in the daemon): kernels "
          f"p50 {res['cold_tick_us']['p50']:.2f} µs p99 {res['cold_tick_us']['p99']:.2f} µs, "
          f"readable p50 {res['baseline_cold_tick_us']['p50']:.2f} µs "
          f"p99 {res['baseline_cold_tick_us']['p99']:.2f} µs")
    print(f"ratio {res['ratio']:.1f}×, target p50 ≤ {TARGET_P50_US:g} µs and p99 ≤ "
          f"{TARGET_P99_US:g} µs: {'met' if res['meets_target'] else 'NOT met'}; "
          f"kernels vs readable over 1000 ticks: max |Δq| = {agree['q_rad']:.1e} rad, "
          f"|Δ heading mean| = {agree['heading_mean_rad']:.1e} rad, "
          f"|Δ cpg| = {agree['cpg_xy']:.1e}; load {' '.join(f'{v:.2f}' for v in res['loadavg'])}")
    if args.json:
        print(json.dumps(res))
    return 0
