"""`crawld view [--robot R|'*'] [--rerun SPEC] [--seconds S]`: the operator's window on the
robots. Subscribes to each daemon's `crawl/{robot}/state` over zenoh and draws every robot in
one Rerun recording, under `robots/{robot}/…`, so a robot host can run with its own Rerun off.

Per state sample (`daemon.state_hz`, 10 Hz by default): commanded and effective speed and turn,
heading, yaw rate and its set-point, the four cells' x, IMU roll and pitch, bridge sample age
and the loop's p99 jitter, on the robot's own `sim_time` timeline and the wall clock; mode
transitions go to `robots/{robot}/events`. A payload that is not a state sample is counted and
skipped. The zenoh callback only queues; Rerun is fed from the main thread.
"""

from __future__ import annotations

import json
import logging
import math
import queue
import signal
import sys
import threading
import time

from crawld.core.gaits import LIMBS
from crawld.telemetry.sink import add_footer, open_sink, parse_spec
from crawld.link.zsession import open_session

log = logging.getLogger("crawld.view")


def scalars(st: dict) -> dict[str, float]:
    """The plotted numbers of one state sample, by entity path under the robot (missing or
    non-numeric fields are left out)."""
    out = {}

    def put(path, v):
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            out[path] = float(v)

    for k in ("speed", "turn", "speed_effective", "turn_effective", "heading_deg",
              "yaw_rate_dps", "yaw_rate_cmd_dps"):
        put(f"command/{k}" if k in ("speed", "turn") else k, st.get(k))
    bridge, loop = st.get("bridge") or {}, st.get("loop") or {}
    put("bridge/age_ms", bridge.get("age_ms"))
    put("loop/jitter_p99_us", (loop.get("jitter_us") or {}).get("p99"))
    put("loop/compute_p99_us", (loop.get("compute_us") or {}).get("p99"))
    for limb, x in zip(LIMBS, (st.get("cpg") or {}).get("x") or ()):
        put(f"cpg/x/{limb}", x)
    imu = (st.get("sensors") or {}).get("imu_angle") or ()
    for name, v in zip(("imu/roll", "imu/pitch"), imu):
        put(name, v)
    return out


class View:
    def __init__(self, rr, rec):
        self._rr, self._rec = rr, rec
        self.samples: dict[str, int] = {}
        self.bad = 0
        self._mode: dict[str, str] = {}

    def draw(self, robot: str, raw: bytes) -> None:
        try:
            st = json.loads(raw)
            if not isinstance(st, dict) or not isinstance(st.get("mode"), str):
                raise ValueError("not a state sample")
        except (ValueError, UnicodeDecodeError):
            self.bad += 1
            if self.bad == 1:
                log.warning("crawl/%s/state: a payload that is not a state sample (skipped, "
                            "counted)", robot)
            return
        rr, rec = self._rr, self._rec
        rec.set_time("wall_time", timestamp=time.time())
        sim_time = (st.get("sensors") or {}).get("sim_time")
        if isinstance(sim_time, (int, float)) and math.isfinite(sim_time):
            rec.set_time("sim_time", duration=float(sim_time))
        base = f"robots/{robot}"
        for path, v in scalars(st).items():
            rec.log(f"{base}/{path}", rr.Scalars(v))
        changes = [f"mode {t.get('from')} → {t.get('to')}: {t.get('why')}"
                   for t in st.get("transitions") or () if isinstance(t, dict)]
        if not changes and self._mode.get(robot) != st["mode"]:
            changes = [f"mode {st['mode']}" + (f" ({st['fault']})" if st.get("fault") else "")]
        for text in changes:
            rec.log(f"{base}/events", rr.TextLog(text))
        self._mode[robot] = st["mode"]
        self.samples[robot] = self.samples.get(robot, 0) + 1


def main(args, cfg) -> int:
    try:
        kind, target = parse_spec(args.rerun or "spawn")
    except ValueError as e:
        print(str(e), file=sys.stderr)
        return 1
    if kind == "off":
        print("crawld view: --rerun off draws nothing; allowed: spawn|serve|connect=URL|"
              "save=FILE.rrd", file=sys.stderr)
        return 1
    robot = args.robot
    if robot != "*" and (not robot or any(c in robot for c in "/*?$#")):
        print(f"--robot {robot!r}: a robot name (no '/', '*', '?', '$', '#') or '*'",
              file=sys.stderr)
        return 1
    if args.seconds is not None and not (0 < args.seconds <= 7 * 24 * 3600):
        print(f"--seconds {args.seconds:g}: allowed: more than 0, at most a week", file=sys.stderr)
        return 1
    import rerun as rr

    rec = rr.RecordingStream("crawld-view")
    url, _ = open_sink(rr, rec, kind, target, cfg.telemetry, None)
    view = View(rr, rec)
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session((), args.connect or cfg.zenoh.listen, cfg.zenoh.config_file)
    sub = session.declare_subscriber(
        f"crawl/{robot}/state",
        lambda s: inbox.put((str(s.key_expr).split("/")[1], s.payload.to_bytes())))
    if url:
        print(f"crawld view: crawl/{robot}/state → {url}", file=sys.stderr)
    deadline = None if args.seconds is None else time.monotonic() + args.seconds
    try:
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            try:
                name, raw = inbox.get(timeout=0.1)
            except queue.Empty:
                continue
            view.draw(name, raw)
    finally:
        sub.undeclare()
        session.close()
        rec.flush()
        rec.disconnect()
        if kind == "save" and cfg.telemetry.footer == "close":
            add_footer(target)  # streamed without one (flat memory), as the daemon's recording
    print(json.dumps({"robots": view.samples, "bad_payloads": view.bad, "rerun": url}))
    return 0
