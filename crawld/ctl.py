"""`crawld ctl`: one query to a running daemon. Exit 0 accepted, 1 refused (reason on stderr),
2 when no daemon answered within --timeout."""

from __future__ import annotations

import json
import sys

import zenoh

from crawld.zsession import open_session

VALUE_VERBS = ("speed", "turn", "gait", "mode")
MODE_VERBS = ("start", "stop", "rest")


def query(session: zenoh.Session, key: str, payload: str | None, timeout: float):
    """(ok, obj) of the first reply, or None when nobody answered."""
    replies = session.get(key, payload=payload, timeout=timeout)
    for reply in replies:
        if reply.ok is not None:
            return True, json.loads(reply.ok.payload.to_string())
        try:
            return False, json.loads(reply.err.payload.to_string())
        except (json.JSONDecodeError, UnicodeDecodeError):
            return False, {"error": reply.err.payload.to_string(errors="replace")}
    return None


def main(args, cfg) -> int:
    robot = args.robot
    verb, value = args.verb, args.value
    if verb in VALUE_VERBS and value is None:
        print(f"ctl {verb}: a value is required", file=sys.stderr)
        return 1
    if verb in MODE_VERBS:
        key, payload = f"crawl/{robot}/cmd/mode", verb
    elif verb == "status":
        key, payload = f"crawl/{robot}/status", None
    else:
        key, payload = f"crawl/{robot}/cmd/{verb}", value
    connect = args.connect or cfg.zenoh.listen
    session = open_session((), connect, cfg.zenoh.config_file)
    try:
        res = query(session, key, payload, args.timeout)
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
