"""`crawld bench soak [--minutes M] [--json]`: the realtime stack crawling for M minutes.

`crawld bridge sim --realtime` and `crawld run --rerun save=FILE` (in a temp dir; `--set
telemetry.rerun=off` soaks without Rerun) as separate processes, as deployed. Every sample
period this process reads the RSS of both (/proc), the daemon's status (loop ticks, overruns,
wake-up jitter, telemetry drops, mode) and the load average; it also subscribes to
bridge/command and times the interval between commands from their CLOCK_MONOTONIC stamps, per
window. If the robot falls or the bridge drops out (the gait is still being tuned), the fault
is counted, the sim reset and the crawl started again, so the soak keeps crawling. RSS growth
is reported from the start and from the end of a warm-up (numba JIT, Rerun's buffers and
zenoh's pools fill once), with a least-squares slope. Each window also records the host's
steal, the daemon's page faults and its loop thread's involuntary switches
(crawld.tools.benches.disturb), which name a cause for each window with overruns.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from crawld.link import protocol
from crawld.tools.benches import disturb
from crawld.robots import NAO
from crawld.link.zsession import free_port, open_session, query_json

ROBOT = "soak"
GOAL_RSS_MB = 5.0  # issue 9: RSS growth ≤ 5 MB over 10 minutes, 0 overruns


def rss_mb(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


class _Peer:
    """Our zenoh peer: queries, and the command stream's stamps for the interval figures."""

    def __init__(self, endpoints: list[str]):
        self.s = open_session([], endpoints)
        self._lock = threading.Lock()
        self._stamps: list[int] = []
        self.commands = 0
        self._sub = self.s.declare_subscriber(protocol.keys(ROBOT)["command"], self._on_cmd)

    def _on_cmd(self, sample) -> None:
        try:
            stamp = protocol.decode_command(sample.payload.to_bytes(), NAO.n_joints).stamp_ns
        except protocol.ProtocolError:
            return
        with self._lock:
            self._stamps.append(stamp)
            self.commands += 1

    def take_stamps(self) -> np.ndarray:
        with self._lock:
            out, self._stamps = self._stamps, self._stamps[-1:]
        return np.asarray(out, dtype=np.int64)

    def query(self, key: str, payload=None, timeout: float = 2.0):
        return query_json(self.s, key, payload, timeout)

    def status(self) -> dict | None:
        r = self.query(f"crawl/{ROBOT}/status")
        return r[1] if r else None

    def close(self) -> None:
        self._sub.undeclare()
        self.s.close()


def _wait(cond, timeout: float, what: str):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    raise RuntimeError(f"soak: timed out after {timeout:g} s waiting for {what}")


def _start_crawling(peer: _Peer) -> None:
    _wait(lambda: (peer.status() or {}).get("bridge", {}).get("connected"), 60, "a live bridge")
    _wait(lambda: (peer.query(f"crawl/{ROBOT}/cmd/mode", "start") or (False,))[0], 10, "start")
    _wait(lambda: (peer.status() or {}).get("mode") == "crawling", 20, "crawling")


def _recover(peer: _Peer, st: dict, events: list, t: float) -> None:
    """A fault during the soak: note it, put the robot back (sim reset) and crawl again."""
    events.append({"t_s": round(t, 1), "fault": st["fault"]})
    print(f"  {t:7.1f} s  fault {st['fault']!r}: reset and start again", flush=True)
    if st["fault"] == "fallen":
        peer.query(protocol.keys(ROBOT)["sim_reset"], timeout=10)
        _wait(lambda: (peer.status() or {}).get("fault") != "fallen", 10, "the reset robot")
    _start_crawling(peer)


def _deviation_us(intervals_ns: np.ndarray, period_us: float, min_n: int = 1) -> dict:
    """|command interval − period| in µs (the loop's wake-up plus compute variation): p50, p99,
    max, or None each with fewer than min_n intervals."""
    if len(intervals_ns) < min_n:
        return {"p50": None, "p99": None, "max": None}
    dev = np.abs(intervals_ns / 1e3 - period_us)
    p50, p99 = np.percentile(dev, [50, 99])
    return {"p50": round(float(p50), 1), "p99": round(float(p99), 1),
            "max": round(float(dev.max()), 1)}


def _growth(t_min: np.ndarray, mb: np.ndarray, warm: int) -> dict:
    post_t, post = t_min[warm:], mb[warm:]
    slope = float(np.polyfit(post_t, post, 1)[0]) if len(post) >= 3 else None
    return {"start": round(float(mb[0]), 1), "after_warmup": round(float(mb[warm]), 1),
            "end": round(float(mb[-1]), 1), "peak": round(float(mb.max()), 1),
            "growth_mb": round(float(mb[-1] - mb[0]), 2),
            "growth_after_warmup_mb": round(float(mb[-1] - mb[warm]), 2),
            "slope_mb_per_min": None if slope is None else round(slope, 3)}


def _spawn(argv: list[str], log_path: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "crawld", *argv], stdout=open(log_path, "w"),
                            stderr=subprocess.STDOUT, start_new_session=True)


def _stop(p: subprocess.Popen, timeout: float = 15.0) -> int | None:
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    return p.returncode


def main(args, cfg) -> int:
    minutes = args.minutes if args.minutes is not None else (
        args.seconds / 60 if args.seconds is not None else 10.0)
    if not (math.isfinite(minutes) and 0 < minutes <= 24 * 60):
        print(f"--minutes {minutes!r}: must be > 0 and <= 1440", file=sys.stderr)
        return 1
    total = minutes * 60
    every = min(10.0, max(1.0, total / 30))  # sample period, s
    warmup = min(60.0, total / 5)
    period_us = 1e6 / cfg.loop.rate_hz
    extra = (["--config", args.config] if args.config else []) + [
        a for s in args.set for a in ("--set", s)]
    tmp = tempfile.mkdtemp(prefix="crawld-soak-")
    rrd = os.path.join(tmp, "soak.rrd")
    d_ep, b_ep = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    bridge = _spawn(["bridge", "sim", "--realtime", "--robot", ROBOT, "--listen", b_ep,
                     "--connect", d_ep, *extra], os.path.join(tmp, "bridge.log"))
    daemon_argv = ["run", "--robot", ROBOT, "--listen", d_ep, "--connect", b_ep, *extra]
    # Rerun saving by default; `--set telemetry.rerun=SPEC` (e.g. off) soaks with that instead
    chosen = [s.partition("=")[2] for s in args.set if s.partition("=")[0].strip() == "telemetry.rerun"]
    rerun = chosen[-1] if chosen else f"save={rrd}"
    daemon = _spawn(daemon_argv if chosen else [*daemon_argv, "--rerun", rerun],
                    os.path.join(tmp, "daemon.log"))
    peer = _Peer([d_ep, b_ep])
    try:
        _wait(lambda: daemon.poll() is not None or peer.status(), 30, "the daemon")
    except RuntimeError:
        pass
    if daemon.poll() is not None and not chosen:  # soak without Rerun then, and say so
        rerun = f"off (--rerun save= failed: exit {daemon.returncode}, see {tmp}/daemon.log)"
        print(f"soak: {rerun}", file=sys.stderr)
        daemon = _spawn(daemon_argv, os.path.join(tmp, "daemon-norerun.log"))
    samples, events, all_intervals = [], [], []
    print(f"soak: {minutes:g} min realtime sim + daemon (--rerun {rerun}), sample every "
          f"{every:g} s, load {os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus", flush=True)
    try:
        _start_crawling(peer)
        peer.take_stamps()
        counters, last_overruns = disturb.Counters(daemon.pid), 0
        t0 = time.monotonic()
        nxt = t0
        while True:
            nxt += every
            time.sleep(max(0.0, nxt - time.monotonic()))
            t = time.monotonic() - t0
            for name, p in (("daemon", daemon), ("bridge", bridge)):
                if p.poll() is not None:
                    raise RuntimeError(f"soak: the {name} exited ({p.returncode}) after {t:.0f} s;"
                                       f" log in {tmp}")
            st = peer.status() or {}
            stamps = peer.take_stamps()
            intervals = np.diff(stamps)
            all_intervals.append(intervals)
            lp = st.get("loop", {})
            row = {"t_s": round(t, 1), "daemon_rss_mb": rss_mb(daemon.pid),
                   "bridge_rss_mb": rss_mb(bridge.pid), "mode": st.get("mode"),
                   "ticks": lp.get("ticks"), "overruns": lp.get("overruns"),
                   "jitter_us": lp.get("jitter_us"), "compute_us": lp.get("compute_us"),
                   "cmd_interval_us": _deviation_us(intervals, period_us, min_n=2),
                   "commands": int(len(stamps)), "telemetry_drops": st.get("telemetry_drops"),
                   "load1": round(os.getloadavg()[0], 2),
                   "rrd_mb": round(os.path.getsize(rrd) / 2**20, 2) if os.path.exists(rrd) else None,
                   **counters.window()}
            row["overruns_new"] = (row["overruns"] or 0) - last_overruns
            last_overruns = row["overruns"] or 0
            samples.append(row)
            ci = row["cmd_interval_us"]
            print(f"  {t:7.1f} s  rss daemon {row['daemon_rss_mb']:.1f} MB bridge "
                  f"{row['bridge_rss_mb']:.1f} MB  overruns {row['overruns']}  jitter p99 "
                  f"{(row['jitter_us'] or {}).get('p99')} µs  cmd interval p99 {ci['p99']} µs  "
                  f"{row['mode']}  load {row['load1']}  steal {row['steal_ms']} ms", flush=True)
            if st.get("mode") == "fault":
                _recover(peer, st, events, t)
            if t >= total:
                break
    finally:
        peer.close()
        rc_d = _stop(daemon)
        rc_b = _stop(bridge)
    out = _result(minutes, samples, events, all_intervals, warmup, period_us, cfg, rerun, rc_d, rc_b)
    _print(out)
    if args.json:
        print(json.dumps(out))
    return 0


def _result(minutes, samples, events, all_intervals, warmup, period_us, cfg, rerun, rc_d, rc_b):
    t_min = np.array([s["t_s"] for s in samples]) / 60
    warm = int(np.searchsorted(t_min, warmup / 60))
    warm = min(warm, len(samples) - 1)
    intervals = np.concatenate(all_intervals) if all_intervals else np.zeros(0)
    last = samples[-1]
    loads = [s["load1"] for s in samples]
    return {
        "minutes": minutes,
        "rate_hz": cfg.loop.rate_hz,
        "daemon_rss_mb": _growth(t_min, np.array([s["daemon_rss_mb"] for s in samples]), warm),
        "bridge_rss_mb": _growth(t_min, np.array([s["bridge_rss_mb"] for s in samples]), warm),
        "warmup_s": round(float(t_min[warm] * 60), 1),
        "overruns": last["overruns"],
        "ticks": last["ticks"],
        "jitter_us": last["jitter_us"],
        "compute_us": last["compute_us"],
        "cmd_interval_us": {
            **_deviation_us(intervals, period_us),
            "p99_per_window_max": max((s["cmd_interval_us"]["p99"] or 0) for s in samples)},
        "commands": int(len(intervals)),
        "faults": events,
        "disturbances": disturb.attribute(samples, 1e3 / cfg.loop.rate_hz),
        "telemetry": {"rerun": rerun, "rrd_mb": last["rrd_mb"],
                      "drops": last["telemetry_drops"]},
        "load1": {"min": min(loads), "mean": round(sum(loads) / len(loads), 2), "max": max(loads)},
        "cpus": os.cpu_count(),
        "exit": {"daemon": rc_d, "bridge": rc_b},
        "goal": {"rss_growth_mb": GOAL_RSS_MB, "overruns": 0},
        "samples": samples,
    }


def _print(out: dict) -> None:
    d, b = out["daemon_rss_mb"], out["bridge_rss_mb"]
    print(f"soak {out['minutes']:g} min: daemon RSS {d['start']} → {d['end']} MB (growth "
          f"{d['growth_mb']} MB, {d['growth_after_warmup_mb']} MB after {out['warmup_s']:g} s "
          f"warm-up, slope {d['slope_mb_per_min']} MB/min)")
    print(f"  bridge RSS {b['start']} → {b['end']} MB (growth {b['growth_mb']} MB, "
          f"{b['growth_after_warmup_mb']} MB after warm-up, slope {b['slope_mb_per_min']} MB/min)")
    print(f"  loop: {out['ticks']} ticks, {out['overruns']} overruns, wake-up jitter "
          f"{out['jitter_us']}, command interval deviation {out['cmd_interval_us']} µs")
    dist = out["disturbances"]
    print(f"  overruns by window: {dist['windows']}; unexplained {dist['unexplained_overruns']} "
          f"(steal in quiet windows: median {dist['quiet_steal_ms_median']} ms)")
    print(f"  faults: {len(out['faults'])} {out['faults']}; telemetry {out['telemetry']}; load "
          f"{out['load1']} on {out['cpus']} cpus; exit codes {out['exit']}")
