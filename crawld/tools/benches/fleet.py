"""`crawld bench fleet`: command latency through zero, one and two crawld-routers, and N robots
publishing their state through one router (issue 17's figures).

This process plays the operator and does what `crawld ctl speed X` does on an open session:
a query on crawl/R/cmd/speed, timed from the get to the daemon's first reply, parsed. The
commands to the robot alternate with the same commands to a bare echo (a queryable that
answers with the payload: the daemon's kind of session in the daemon's place in the
topology, and nothing of crawld beyond opening it), so each figure has its baseline measured
alongside it, under the same load.

1. One robot (a real `crawld run` and its real `crawld bridge mujoco --realtime`, crawling):
   `direct` (operator, daemon and echo are peers, as `crawld ctl --connect` to a daemon),
   `one_router` (all clients of one crawld-router), `two_routers` (operator on router A; the
   robot and the echo clients of router B, which links to A: docs/deploy.md's two sites).
   These routers have no access control (it is not done across a link yet).
2. N robots (default 8) at --rate Hz (default 25, see FLEET_RATE_HZ), every daemon and
   bridge a client of one crawld-router configured by `crawld acl` (usrpwd, per-robot access
   control; the echo is one more robot there), as a lab runs them: the rate of crawl/R/state
   received per robot, the router's CPU (/proc utime+stime over the window; baseline: the
   same router idle for 2 s before any robot connects), the robots' processes' CPU, and the
   command latency to the first robot with all N crawling.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from crawld.tools.benches import fleetnet as net
from crawld.tools.benches.latency import stats
from crawld.link.zsession import open_session, query_json

TOPOLOGIES = ("direct", "one_router", "two_routers")
ROBOT = "nao"
OPERATOR = "bench"  # the lab's operator user (granted *)
# The fleet's control rate. A robot pair (daemon + MuJoCo bridge) at the default 100 Hz takes
# ~36 % of one core here, so 8 of them need ~3 of the 2 cores (docs/benchmarks.md); at 25 Hz
# a pair takes ~15 %. The state stays at daemon.state_hz (20 Hz) whatever the rate.
FLEET_RATE_HZ = 25.0
IDLE_S = 2.0  # the router's own CPU, before any robot connects


def commands(session, robots: list[str], seconds: float, period: float = 0.01) -> dict:
    """Round after round, one `speed` query to each robot in turn (the order alternating),
    every `period` s: robot → array of latencies in µs of the accepted ones, and "failed"
    (refused, or no reply within 2 s)."""
    lat = {r: [] for r in robots}
    failed, n = 0, 0
    end = time.monotonic() + seconds
    nxt = time.monotonic()
    while time.monotonic() < end:
        n += 1
        for r in (robots if n % 2 else robots[::-1]):
            value = "1.1" if n % 2 else "1.0"
            t0 = time.perf_counter_ns()
            res = query_json(session, f"crawl/{r}/cmd/speed", value, 2.0)
            t1 = time.perf_counter_ns()
            if res and res[0]:
                lat[r].append((t1 - t0) / 1000.0)
            else:
                failed += 1
        nxt += period
        time.sleep(max(0.0, nxt - time.monotonic()))
    return {**{r: np.array(v) for r, v in lat.items()}, "failed": failed}


def _answering(session, robots: list[str], procs, timeout: float = 60.0) -> None:
    """Until each robot answers a command (routes and declarations take a moment to spread)."""
    deadline = time.monotonic() + timeout
    for r in robots:
        while not (query_json(session, f"crawl/{r}/cmd/speed", "1.0", 1.0) or (None,))[0]:
            procs.check()
            if time.monotonic() > deadline:
                raise RuntimeError(f"crawl/{r}/cmd/speed: no answer within {timeout:g} s")
            time.sleep(0.05)  # a query nobody can route to returns at once


def _pair(lat: dict, robot: str) -> dict:
    out = {"crawld": stats(lat[robot]), "echo": stats(lat[net.ECHO_ROBOT]),
           "failed": lat["failed"]}
    if out["crawld"]["p99_us"] and out["echo"]["p99_us"]:
        out["ratio_p99"] = round(out["crawld"]["p99_us"] / out["echo"]["p99_us"], 2)
    return out


def topology(tmp: Path, name: str, seconds: float) -> dict:
    d = tmp / name
    d.mkdir()
    procs = net.Procs(d)
    try:
        if name == "direct":
            echo_ep = net.ep()
            net.echo(procs, listen=echo_ep)
            session = open_session((), [net.robot(procs, ROBOT), echo_ep])
        else:
            a = net.ep()
            net.router(procs, "router-a", net.router_config(d / "a.json5", a))
            b = a
            if name == "two_routers":
                b = net.ep()
                net.router(procs, "router-b", net.router_config(d / "b.json5", b, a))
            robot_conf = net.client_config(d / "robot.json5", b)
            net.robot(procs, ROBOT, robot_conf, robot_conf)
            net.echo(procs, conf=robot_conf)
            session = open_session((), (), str(net.client_config(d / "operator.json5", a)))
        try:
            net.crawling(session, [ROBOT], procs)
            _answering(session, [ROBOT, net.ECHO_ROBOT], procs)
            commands(session, [ROBOT, net.ECHO_ROBOT], 1.0)  # warm-up
            lat = commands(session, [ROBOT, net.ECHO_ROBOT], seconds)
            procs.check()
        finally:
            session.close()
    finally:
        procs.stop_all()
    return _pair(lat, ROBOT)


def fleet(tmp: Path, n: int, seconds: float, rate_hz: float) -> dict:
    robots = [f"nao{i + 1}" for i in range(n)]
    labdir = net.lab(tmp, robots, OPERATOR)
    procs = net.Procs(tmp)
    counts, last = {r: 0 for r in robots}, {}
    try:
        router = net.router(procs, "router", labdir / "router.json5")
        i0, it0 = net.cpu_s(router.pid), time.monotonic()  # baseline: the router idle
        time.sleep(IDLE_S)
        idle = 100 * (net.cpu_s(router.pid) - i0) / (time.monotonic() - it0)
        for r in robots:
            net.robot(procs, r, labdir / f"daemon-{r}.json5", labdir / f"bridge-{r}.json5",
                      rate_hz)
        net.echo(procs, conf=labdir / f"daemon-{net.ECHO_ROBOT}.json5")
        session = open_session((), (), str(labdir / f"{OPERATOR}.json5"))
        try:
            def on_state(sample):
                r = str(sample.key_expr).split("/")[1]
                if r in counts:
                    counts[r] += 1
                    last[r] = sample.payload.to_bytes()

            sub = session.declare_subscriber("crawl/*/state", on_state)
            net.crawling(session, robots, procs, timeout=60.0 + 15.0 * n)
            _answering(session, [robots[0], net.ECHO_ROBOT], procs)
            commands(session, [robots[0], net.ECHO_ROBOT], 1.0)  # warm-up
            pairs = [p for p in procs.started if p.name.split("-")[0] in ("daemon", "bridge")]
            c0, n0, t0 = net.cpu_s(router.pid), dict(counts), time.monotonic()
            o0 = sum(net.cpu_s(p.pid) for p in pairs)
            lat = commands(session, [robots[0], net.ECHO_ROBOT], seconds)
            c1, n1, t1 = net.cpu_s(router.pid), dict(counts), time.monotonic()
            o1 = sum(net.cpu_s(p.pid) for p in pairs)
            procs.check()
            sub.undeclare()
        finally:
            session.close()
    finally:
        procs.stop_all()
    window = t1 - t0
    rates = {r: round((n1[r] - n0[r]) / window, 2) for r in robots}
    modes = {r: json.loads(last[r]).get("mode") if r in last else None for r in robots}
    return {"robots": n, "rate_hz": rate_hz, "window_s": round(window, 2), "state_hz": rates,
            "state_hz_min": min(rates.values()), "modes": modes,
            "router_cpu_pct": round(100 * (c1 - c0) / window, 1),
            "router_idle_cpu_pct": round(idle, 1),
            "robots_cpu_pct": round(100 * (o1 - o0) / window, 1),
            "command": _pair(lat, robots[0])}


def _line(name: str, r: dict) -> str:
    c, e = r["crawld"], r["echo"]
    return (f"{name:12} crawld p50 {c['p50_us']} µs p99 {c['p99_us']} µs ({c['n']})  |  bare echo"
            f" p50 {e['p50_us']} µs p99 {e['p99_us']} µs  |  p99 ratio {r.get('ratio_p99')}")


def main(args, cfg) -> int:
    seconds = args.seconds or 10.0
    n, rate = getattr(args, "robots", 8), getattr(args, "rate", FLEET_RATE_HZ)
    if not (1 <= n <= 64 and 0 < seconds <= 3600 and 10 <= rate <= 500):
        print("bench fleet: --robots 1 to 64, --seconds more than 0 to 3600, --rate 10 to 500",
              file=sys.stderr)
        return 1
    out = {"seconds": seconds, "bridge": "mujoco --realtime", "load_start": os.getloadavg()}
    # SIGTERM unwinds like Ctrl-C: every `finally` stops the processes it started
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    with tempfile.TemporaryDirectory(prefix="crawld-fleet-") as tmp:
        try:
            out["command"] = {t: topology(Path(tmp), t, seconds) for t in TOPOLOGIES}
            out["fleet"] = fleet(Path(tmp), n, seconds, rate)
        except RuntimeError as e:
            print(f"bench fleet: {e}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            return 130
    out["load_end"] = os.getloadavg()
    print("command (query on crawl/R/cmd/speed → reply), interleaved with a bare zenoh echo:")
    for t in TOPOLOGIES:
        print(_line(t, out["command"][t]))
    f = out["fleet"]
    print(f"{n} robots at {rate:g} Hz through one crawld-router (crawld acl): state received "
          f"{min(f['state_hz'].values())}-{max(f['state_hz'].values())} Hz per robot, "
          f"router CPU {f['router_cpu_pct']} % (idle {f['router_idle_cpu_pct']} %), "
          f"robots' processes {f['robots_cpu_pct']} %")
    print(_line("fleet cmd", f["command"]))
    if args.json:
        print(json.dumps(out))
    return 0
