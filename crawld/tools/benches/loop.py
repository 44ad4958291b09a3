"""`crawld bench loop`: wake-up jitter of the real control-loop Ticker at cfg.loop.rate_hz
against a naive `time.sleep(period)` loop, in the same process, one after the other."""

from __future__ import annotations

import json
import math
import os
import sys
import time

import numpy as np

from crawld.daemon.loop import Ticker
from crawld.rt import gc_guard, realtime_setup


def _us(samples_ns: np.ndarray) -> dict:
    p50, p99 = np.percentile(samples_ns, [50, 99])
    return {"p50": round(p50 / 1e3, 2), "p99": round(p99 / 1e3, 2),
            "max": round(float(samples_ns.max()) / 1e3, 2)}


def run_ticker(rate_hz: float, spin_us: float, n: int, telemetry=None) -> dict:
    """The daemon's loop shape: n deadlines of the grid. With telemetry, each tick logs one
    record through the real Telemetry.log path (as the daemon does), else the body is empty."""
    from crawld.telemetry.stream import TickRecord

    ticker = Ticker(rate_hz, spin_us, stats=None)
    if telemetry is not None:
        telemetry.gate = ticker.quiet_gate()
    z4, z26 = np.zeros(4), np.zeros(26)
    k = 0
    while k < n:
        k = ticker.wait()
        ticker.mark_compute_start()
        if telemetry is not None:
            telemetry.log(TickRecord(
                tick=k, t=k / rate_hz, x=z4 + math.cos(k / 50), y=z4 + math.sin(k / 50),
                q_target=z26, q_meas=z26, imu=np.zeros(3), pose=np.array([0, 0, .2, 0, 0, 0, 1.0]),
                pose_valid=True, speed_cmd=1.0, turn_cmd=0.0, speed=1.0, turn=0.0, jitter_us=0.0,
                compute_us=0.0, mode="crawling"))
        ticker.mark_compute_end()
    return ticker.summary()


def run_telemetry_pair(cfg, spec: str, n: int) -> dict:
    """Loop jitter with Rerun telemetry `spec` against telemetry off, same body, same run."""
    from crawld.telemetry.stream import Telemetry

    rate, spin = cfg.loop.rate_hz, cfg.loop.spin_us
    off = run_ticker(rate, spin, n, Telemetry("off", cfg.telemetry))
    tel = Telemetry(spec, cfg.telemetry)
    try:
        on = run_ticker(rate, spin, n, tel)
    finally:
        tel.close()
    p_off, p_on = off["jitter_us"]["p99"], on["jitter_us"]["p99"]
    return {"spec": spec, "off_jitter_us": off["jitter_us"], "on_jitter_us": on["jitter_us"],
            "off_overruns": off["overruns"], "on_overruns": on["overruns"], "drops": tel.drops,
            "p99_ratio_on_vs_off": round(p_on / p_off, 3) if p_off else None}


def run_naive(rate_hz: float, n: int) -> dict:
    """What a first attempt looks like: sleep one period after each tick. Jitter is the
    oversleep of each call; drift is how far the n-th tick lands behind t0 + n·period."""
    period = 1.0 / rate_hz
    period_ns = round(1e9 / rate_hz)
    late = np.zeros(n, np.int64)
    t0 = time.monotonic_ns()
    for i in range(n):
        before = time.monotonic_ns()
        time.sleep(period)
        late[i] = time.monotonic_ns() - before - period_ns
    drift_ns = time.monotonic_ns() - t0 - n * period_ns
    return {"jitter_us": _us(late), "drift_ms": round(drift_ns / 1e6, 2)}


def main(args, cfg) -> int:
    seconds = 10.0 if args.seconds is None else args.seconds
    if not (math.isfinite(seconds) and 0 < seconds <= 86400):
        print(f"--seconds {seconds!r}: must be > 0 and <= 86400", file=sys.stderr)
        return 1
    rate = cfg.loop.rate_hz
    n = max(1, round(seconds * rate))
    load = os.getloadavg()
    print(realtime_setup(cfg.loop))
    print(f"load average before: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cpus")
    with gc_guard(cfg.loop.gc_freeze):
        print(f"Ticker: {n} ticks at {rate:g} Hz, spin {cfg.loop.spin_us:g} us ...", flush=True)
        real = run_ticker(rate, cfg.loop.spin_us, n)
        print(f"naive time.sleep loop: {n} ticks ...", flush=True)
        naive = run_naive(rate, n)
        rerun = run_telemetry_pair(cfg, args.rerun, n) if getattr(args, "rerun", None) else None
    j, b = real["jitter_us"], naive["jitter_us"]
    print(f"Ticker jitter us   p50 {j['p50']:8.2f}  p99 {j['p99']:8.2f}  max {j['max']:9.2f}"
          f"  overruns {real['overruns']}")
    print(f"naive  jitter us   p50 {b['p50']:8.2f}  p99 {b['p99']:8.2f}  max {b['max']:9.2f}"
          f"  drift {naive['drift_ms']} ms after {seconds:g} s")
    print(f"Ticker compute (empty tick body) us p50 {real['compute_us']['p50']}")
    out = {
        "rate_hz": rate,
        "seconds": seconds,
        "jitter_us": j,
        "overruns": real["overruns"],
        "baseline_jitter_us": b,
        "ticks": real["ticks"],
        "spin_us": cfg.loop.spin_us,
        "ratio_p99": round(b["p99"] / j["p99"], 1) if j["p99"] else None,
        "baseline_drift_ms": naive["drift_ms"],
        "loadavg_1m": round(load[0], 2),
    }
    if rerun is not None:
        print(f"telemetry {rerun['spec']}: p99 {rerun['on_jitter_us']['p99']} us vs off "
              f"{rerun['off_jitter_us']['p99']} us (ratio {rerun['p99_ratio_on_vs_off']}), "
              f"overruns {rerun['on_overruns']} vs {rerun['off_overruns']}, drops {rerun['drops']}")
        out["rerun"] = rerun
    if args.json:
        print(json.dumps(out))
    return 0
