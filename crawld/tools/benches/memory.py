"""`crawld bench memory [--seconds S] [--json]`: the daemon's resident memory after S s of
crawling (issue 30: ≤ 100 MB with telemetry off, on a NAO's 1 GB).

`crawld bridge sim --realtime` and `crawld run --rerun off` as separate processes, as deployed
(crawld.tools.benches.soak's helpers); the crawl is started as `crawld ctl start` does, and after
S s (default 60) of crawling this process reads both processes' /proc/PID/status (VmRSS, VmHWM)
and /proc/PID/smaps_rollup (resident pages split into file-backed, i.e. shared libraries that the
kernel can drop and re-read, and anonymous, i.e. the heap that it cannot), and the heavy modules
the daemon has loaded (/proc/PID/maps: which of them have their shared library mapped).
`--set K=V` goes to both processes (e.g. `--set daemon.jit=false`).
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import tempfile
import time

from crawld.link.zsession import free_port
from crawld.tools.benches.soak import (ROBOT, _Peer, _recover, _spawn, _start_crawling, _stop,
                                       _wait)

GOAL_MB = 100.0  # issue 30
# shared libraries that name a heavy import when the daemon has them mapped
LIBS = {"llvmlite": "libllvmlite", "rerun": "rerun_bindings", "pybullet": "pybullet",
        "mujoco": "libmujoco", "matplotlib": "matplotlib", "zenoh": "zenoh",
        "pydantic": "pydantic_core", "numpy": "_multiarray_umath"}


def memory(pid: int) -> dict:
    """VmRSS, VmHWM and smaps_rollup's split of the resident set, MB."""
    out = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "VmHWM"):
                out[k] = round(int(v.split()[0]) / 1024, 1)
    with open(f"/proc/{pid}/smaps_rollup") as f:
        roll = dict(re.findall(r"^(\w+):\s+(\d+) kB", f.read(), re.M))
    anon = int(roll.get("Anonymous", 0))
    out["anonymous"] = round(anon / 1024, 1)
    out["file_backed"] = round((int(roll["Rss"]) - anon) / 1024, 1)
    out["pss"] = round(int(roll["Pss"]) / 1024, 1)
    return out


def libraries(pid: int) -> list[str]:
    with open(f"/proc/{pid}/maps") as f:
        maps = f.read()
    return sorted(name for name, lib in LIBS.items() if lib in maps)


def main(args, cfg) -> int:
    seconds = args.seconds if args.seconds is not None else (
        args.minutes * 60 if args.minutes is not None else 60.0)
    if not (math.isfinite(seconds) and 0 < seconds <= 3600):
        print(f"--seconds {seconds!r}: must be > 0 and <= 3600", file=sys.stderr)
        return 1
    extra = (["--config", args.config] if args.config else []) + [
        a for s in args.set for a in ("--set", s)]
    tmp = tempfile.mkdtemp(prefix="crawld-memory-")
    d_ep, b_ep = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    bridge = _spawn(["bridge", "sim", "--realtime", "--robot", ROBOT, "--listen", b_ep,
                     "--connect", d_ep, *extra], os.path.join(tmp, "bridge.log"))
    daemon = _spawn(["run", "--robot", ROBOT, "--listen", d_ep, "--connect", b_ep,
                     "--rerun", "off", *extra], os.path.join(tmp, "daemon.log"))
    peer = None
    try:
        peer = _Peer([d_ep, b_ep])
        _wait(lambda: daemon.poll() is not None or peer.status(), 300, "the daemon")  # numba may compile
        if daemon.poll() is not None:
            print(f"memory: the daemon exited ({daemon.returncode}), see {tmp}/daemon.log",
                  file=sys.stderr)
            return 1
        events, crawling = [], 0
        try:
            _start_crawling(peer)
        except RuntimeError as e:  # counted; the loop below resets and starts again
            events.append({"t_s": 0.0, "error": str(e)})
        started = time.monotonic()
        # crawl for `seconds`; a fault resets the sim and starts again, as the soak does (on a
        # loaded box the realtime bridge can drop out); the seconds spent crawling are counted
        while time.monotonic() - started < seconds:
            st = peer.status() or {}
            crawling += st.get("mode") == "crawling"
            if st.get("fault") or st.get("mode") == "idle":
                t = round(time.monotonic() - started, 1)
                try:
                    if st.get("fault"):
                        _recover(peer, st, events, t)
                    else:
                        _start_crawling(peer)
                except RuntimeError as e:
                    events.append({"t_s": t, "error": str(e)})
            time.sleep(1.0)
        r = peer.query(f"crawl/{ROBOT}/status", timeout=10.0)  # a busy daemon answers late
        st = (r[1] if r else None) or {}
        lp = st.get("loop", {})  # the loop's own figures: is the tick keeping its period?
        result = {"seconds": seconds, "crawling_samples": crawling, "events": events,
                  "mode": st.get("mode"), "goal_mb": GOAL_MB, "jit": cfg.daemon.jit,
                  "loop": {k: lp.get(k) for k in ("ticks", "overruns", "compute_us")},
                  "daemon": memory(daemon.pid), "bridge": memory(bridge.pid),
                  "daemon_libraries": libraries(daemon.pid), "set": list(args.set)}
    finally:
        if peer is not None:
            peer.close()
        _stop(daemon)
        _stop(bridge)
    d, b = result["daemon"], result["bridge"]
    ok = d["VmRSS"] <= GOAL_MB
    print(f"memory after {seconds:g} s ({crawling} 1-s samples crawling, now {result['mode']}), "
          f"telemetry off, daemon.jit {cfg.daemon.jit}, {len(events)} fault(s):")
    for name, m in (("daemon", d), ("bridge", b)):
        print(f"  {name:6s} VmRSS {m['VmRSS']:6.1f} MB (peak {m['VmHWM']:.1f}): anonymous "
              f"{m['anonymous']:.1f}, file-backed {m['file_backed']:.1f}, PSS {m['pss']:.1f}")
    print(f"  daemon maps: {', '.join(result['daemon_libraries'])}; loop {result['loop']}")
    print(f"  goal daemon VmRSS <= {GOAL_MB:g} MB: {'met' if ok else 'NOT met'}")
    if args.json:
        print(json.dumps(result))
    return 0
