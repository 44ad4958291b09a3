"""`crawld ctl`: one query to a running daemon. Exit 0 accepted, 1 refused (reason on stderr),
2 when no daemon answered within --timeout. --wait S first waits up to S seconds for the daemon
and its bridge's first sample (a robot being brought up), then sends: the same exit codes, 2 if
no daemon answered in the wait. `ctl fleet` lists every robot on the network instead: exit 0,
or 2 when none is seen."""

from __future__ import annotations

import json
import sys
import time


from crawld.link.zsession import connected, open_client, open_session, query_json

VALUE_VERBS = ("speed", "turn", "gait", "mode")
MODE_VERBS = ("start", "stop", "rest")
NO_SAMPLE = "no sensor sample from the bridge yet"  # crawld.daemon.controller's refusal


def main(args, cfg) -> int:
    robot = args.robot
    verb, value = args.verb, args.value
    if verb == "fleet":
        return fleet(args, cfg)
    if verb in VALUE_VERBS and value is None:
        print(f"ctl {verb}: a value is required", file=sys.stderr)
        return 1
    if verb == "vel":
        try:
            vx, wz = float(value), float(args.value2)
        except (TypeError, ValueError):
            print("ctl vel: expected VX WZ, two numbers (m/s, rad/s)", file=sys.stderr)
            return 1
        key, payload = f"crawl/{robot}/cmd/vel", json.dumps({"vx": vx, "wz": wz})
    elif verb in MODE_VERBS:
        key, payload = f"crawl/{robot}/cmd/mode", verb
    elif verb == "status":
        key, payload = f"crawl/{robot}/status", None
    else:
        key, payload = f"crawl/{robot}/cmd/{verb}", value
    connect = args.connect or cfg.zenoh.listen
    wait = getattr(args, "wait", None)
    if wait is not None and not (0 <= wait <= 3600):
        print(f"ctl --wait {wait:g}: allowed: 0 to 3600 seconds", file=sys.stderr)
        return 1
    timeout = args.timeout
    t0 = time.monotonic()
    # the timeout (or the wait) covers connecting, learning the daemon's route and its answer
    try:
        session = _open(connect, cfg, max(timeout, wait or 0))
    except ConnectionError as e:
        print(f"no daemon answered on {key}: no connection to {connect} in "
              f"{_waited(t0, wait)} ({e})", file=sys.stderr)
        return 2
    res = None
    try:
        if wait:
            deadline = t0 + wait
            if not _wait_ready(session, f"crawl/{robot}/status", deadline - time.monotonic()):
                if not query_json(session, f"crawl/{robot}/status", None, 0.5):
                    print(f"no daemon answered on crawl/{robot}/status in {_waited(t0, wait)} "
                          f"(connect {connect})", file=sys.stderr)
                    return 2
                print(f"waited {wait:g} s: the daemon answers but has no sample from its bridge; "
                      "sending anyway", file=sys.stderr)
            timeout = max(timeout, deadline - time.monotonic())
        else:
            timeout = max(t0 + timeout - time.monotonic(), 0.001)  # what connecting left
        res = query_json(session, key, payload, timeout)
        # the daemon has the bridge's sample a tick before its controller does: still waiting
        while (wait and res and not res[0] and NO_SAMPLE in str(res[1].get("error"))
               and time.monotonic() < deadline):
            time.sleep(0.05)
            res = query_json(session, key, payload, max(args.timeout, deadline - time.monotonic()))
    finally:
        if session is not None:
            session.close()
    if res is None:
        print(f"no daemon answered on {key} in {_waited(t0, wait)} "
              f"(connect {connect})", file=sys.stderr)
        return 2
    ok, obj = res
    if not ok:
        print(f"refused: {obj.get('error', obj)}", file=sys.stderr)
        return 1
    if verb == "status" and not args.json:
        b = obj.get("bridge", {})
        lp = obj.get("loop", {})
        print(f"{obj.get('robot')}: mode {obj.get('mode')}{' (' + obj['fault'] + ')' if obj.get('fault') else ''}"
              f", speed {obj.get('speed')}, turn {obj.get('turn')}, gait {obj.get('gait')}"
              f", bridge {'connected' if b.get('connected') else 'disconnected'}"
              f", loop p99 jitter {lp.get('jitter_us', {}).get('p99')} µs")
        pr, tc = obj.get("protect") or {}, obj.get("temperature_c") or {}
        if pr:  # the protection: state, hottest joint, battery (unknown: "?")
            print(f"protection {pr.get('state')}{' (' + pr['reason'] + ')' if pr.get('reason') else ''}"
                  f", hottest {tc.get('joint') or '?'} {tc.get('max') if tc.get('max') is not None else '?'} °C"
                  f", battery {pr.get('battery') if pr.get('battery') is not None else '?'}")
    else:
        print(json.dumps(obj))
    return 0


def _open(connect: list[str], cfg, budget: float):
    """ctl's session, connected within budget seconds, else ConnectionError. Several
    endpoints without a config file (daemons listening side by side): a peer of each, since a
    client keeps one link only; else a client (zsession.open_client says why)."""
    if len(connect) > 1 and not cfg.zenoh.config_file:
        t0 = time.monotonic()
        session = open_session((), connect)
        if not connected(session, 1, budget):
            session.close()
            raise ConnectionError("none of them accepted a connection")
        # the others may still be connecting: give them what is left of the budget's first
        # second at most, the rest is the queries'
        connected(session, len(connect), min(1.0, budget - (time.monotonic() - t0)))
        return session
    return open_client(connect, cfg.zenoh.config_file, budget)


def _waited(t0: float, wait: float | None) -> str:
    """What was actually waited, for the error message: measured, and the --wait asked."""
    took = f"{time.monotonic() - t0:.1f} s"
    return f"{took} (--wait {wait:g} s)" if wait else took


def _wait_ready(session, status_key: str, seconds: float) -> bool:
    """Until the daemon answers its status with a connected bridge (it has a sensor sample),
    or `seconds` pass: polled, each query bounded by what is left."""
    deadline = time.monotonic() + seconds
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        res = query_json(session, status_key, None, min(1.0, left))
        if res and res[0] and res[1].get("bridge", {}).get("connected"):
            return True
        # not up yet (no answer can also come at once while the session is still connecting)
        time.sleep(min(0.1, max(0.0, deadline - time.monotonic())))


def robots_seen(session, timeout: float) -> dict[str, set[str]]:
    """Robot name → which of its processes hold a liveliness token ("daemon", "bridge"). A
    liveliness get comes back at once, empty, while the session has not learned the tokens
    yet: asked again, after a short backoff, until one is seen or the timeout passes."""
    deadline = time.monotonic() + timeout
    pause = 0.01
    while True:
        seen: dict[str, set[str]] = {}
        left = deadline - time.monotonic()
        for reply in session.liveliness().get("crawl/*/alive/*", timeout=max(left, 0.001)):
            if reply.ok is not None:
                _, robot, _, who = str(reply.ok.key_expr).split("/")
                seen.setdefault(robot, set()).add(who)
        left = deadline - time.monotonic()
        if seen or left <= 0:
            return seen
        time.sleep(min(pause, left))
        pause = min(2 * pause, 0.25)


def fleet_rows(session, timeout: float) -> list[dict]:
    """One row per robot seen: its liveliness and what its daemon's status says. The status
    queries go out together, one per robot on its own key (a router's per-robot access control
    passes `crawl/nao1/status` to nao1's daemon, never a wildcard query); one left unanswered
    is asked again alone in the time left (its route may be learned after its token)."""
    deadline = time.monotonic() + timeout
    seen = robots_seen(session, timeout)
    left = max(deadline - time.monotonic(), 0.001)
    pending = {robot: session.get(f"crawl/{robot}/status", timeout=left)
               for robot in sorted(seen) if "daemon" in seen[robot]}
    status = {}
    for robot, replies in pending.items():
        for reply in replies:
            if reply.ok is not None:
                status[robot] = json.loads(reply.ok.payload.to_string())
                break
    for robot in pending:
        left = deadline - time.monotonic()
        if robot not in status and left > 0:
            res = query_json(session, f"crawl/{robot}/status", None, left)
            if res and res[0]:
                status[robot] = res[1]
    rows = []
    for robot in sorted(seen):
        st, alive = status.get(robot), seen[robot]
        row = {"robot": robot, "daemon": "daemon" in alive, "bridge_alive": "bridge" in alive}
        if st is not None:
            b, lp = st.get("bridge", {}), st.get("loop", {})
            row.update(mode=st.get("mode"), fault=st.get("fault"), speed=st.get("speed"),
                       turn=st.get("turn"), bridge_connected=b.get("connected"),
                       bridge_age_ms=b.get("age_ms"),
                       loop_jitter_p99_us=lp.get("jitter_us", {}).get("p99"),
                       loop_compute_p99_us=lp.get("compute_us", {}).get("p99"))
            # a bridge attached to its daemon alone (a robot host whose daemon is a peer of
            # the router, no gossip) has its token seen by that daemon only: its word counts
            row["bridge_alive"] = row["bridge_alive"] or bool(b.get("alive"))
        rows.append(row)
    return rows


def fleet(args, cfg) -> int:
    connect = args.connect or cfg.zenoh.listen
    t0 = time.monotonic()
    try:
        session, refused = _open(connect, cfg, args.timeout), ""
    except ConnectionError as e:
        session, refused = None, f": no connection ({e})"
    rows = []
    if session is not None:
        try:
            rows = fleet_rows(session, max(args.timeout - (time.monotonic() - t0), 0.001))
        finally:
            session.close()
    if args.json:
        print(json.dumps({"robots": rows}))
    else:
        print(f"{'robot':12} {'mode':10} {'fault':10} {'speed':>5} {'turn':>5} "
              f"{'bridge':12} {'age ms':>7} {'p99 µs':>7}")
        for r in rows:
            bridge = ("connected" if r.get("bridge_connected") else
                      "alive" if r["bridge_alive"] else "none")
            mode = r.get("mode") or ("no daemon" if not r["daemon"] else "?")
            print(f"{r['robot']:12} {mode:10} {r.get('fault') or '-':10} "
                  f"{_num(r.get('speed')):>5} {_num(r.get('turn')):>5} {bridge:12} "
                  f"{_num(r.get('bridge_age_ms')):>7} {_num(r.get('loop_jitter_p99_us')):>7}")
    if not rows:
        print(f"no robot seen in {_waited(t0, None)} (connect {connect}){refused}",
              file=sys.stderr)
        return 2
    return 0


def _num(v) -> str:
    return "-" if v is None else f"{v:g}"
