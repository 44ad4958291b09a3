"""`crawld ctl`: one query to a running daemon. Exit 0 accepted, 1 refused (reason on stderr),
2 when no daemon answered within --timeout."""

from __future__ import annotations

import json
import sys

from crawld.zsession import open_session, query_json

VALUE_VERBS = ("speed", "turn", "gait", "mode")
MODE_VERBS = ("start", "stop", "rest")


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
    session = open_session((), connect, cfg.zenoh.config_file)
    try:
        res = query_json(session, key, payload, args.timeout)
    finally:
        session.close()
    if res is None:
        print(f"no daemon answered on {key} within {args.timeout:g} s (connect {connect})",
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
