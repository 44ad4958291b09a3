"""`crawld ctl`: one query to a running daemon. Exit 0 accepted, 1 refused (reason on stderr),
2 when no daemon answered within --timeout. --wait S first waits up to S seconds for the daemon
and its bridge's first sample (a robot being brought up), then sends: the same exit codes, 2 if
no daemon answered in the wait."""

from __future__ import annotations

import json
import sys
import time

from crawld.zsession import open_session, query_json

VALUE_VERBS = ("speed", "turn", "gait", "mode")
MODE_VERBS = ("start", "stop", "rest")
NO_SAMPLE = "no sensor sample from the bridge yet"  # crawld.controller's refusal


def main(args, cfg) -> int:
    robot = args.robot
    verb, value = args.verb, args.value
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
    session = open_session((), connect, cfg.zenoh.config_file)
    timeout = args.timeout
    try:
        if wait:
            deadline = time.monotonic() + wait
            if not _wait_ready(session, f"crawl/{robot}/status", wait):
                if not query_json(session, f"crawl/{robot}/status", None, 0.5):
                    print(f"no daemon answered on crawl/{robot}/status within --wait {wait:g} s "
                          f"(connect {connect})", file=sys.stderr)
                    return 2
                print(f"waited {wait:g} s: the daemon answers but has no sample from its bridge; "
                      "sending anyway", file=sys.stderr)
            # the command goes out on a fresh session: one opened before the daemon existed
            # had its status queries answered but its first command query left unanswered here
            # (seen with zenoh 1.10 peers; a session opened after the daemon is up never was)
            session.close()
            session = open_session((), connect, cfg.zenoh.config_file)
            timeout = max(timeout, deadline - time.monotonic())
        res = query_json(session, key, payload, timeout)
        # the daemon has the bridge's sample a tick before its controller does: still waiting
        while (wait and res and not res[0] and NO_SAMPLE in str(res[1].get("error"))
               and time.monotonic() < deadline):
            time.sleep(0.05)
            res = query_json(session, key, payload, max(args.timeout, deadline - time.monotonic()))
    finally:
        session.close()
    if res is None:
        print(f"no daemon answered on {key} within {timeout:g} s (connect {connect})",
              file=sys.stderr)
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
    else:
        print(json.dumps(obj))
    return 0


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
