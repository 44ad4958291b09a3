"""What every bridge shares: the command watchdog and the zenoh side of the bridge protocol.

A bridge process owns a robot (PyBullet or NAOqi) and one BridgeServer. The server decodes
commands (refusing malformed ones: counted, logged, never applied), publishes sensor samples,
holds the liveliness token and answers bridge/status.
"""

from __future__ import annotations

import json
import logging
import signal
import threading
import time

import zenoh

from crawld.link import protocol
from crawld import robots
from crawld.robots import NAO
from crawld.link.zsession import control_publisher, open_session, reply_json

log = logging.getLogger("crawld.bridge")


class Watchdog:
    """Command watchdog, pure (time passed in, seconds).

    waiting: no command yet · ok: commands arriving · hold: none for watchdog_s, keep the last
    targets · relax: none for watchdog_s + relax_after_s, stiffness ramps to 0 over ramp_s ·
    relaxed: stiffness is 0.
    """

    def __init__(self, watchdog_s: float, relax_after_s: float, ramp_s: float):
        self.watchdog_s, self.relax_after_s, self.ramp_s = watchdog_s, relax_after_s, ramp_s
        self.last: float | None = None

    def command_received(self, now: float) -> None:
        self.last = now

    def expire(self, now: float) -> None:
        """Commands will not come (the daemon is gone): hold from now, relax from there."""
        if self.last is not None and self.state(now) == "ok":
            self.last = now - self.watchdog_s

    def silence(self, now: float) -> float:
        return 0.0 if self.last is None else now - self.last

    def state(self, now: float) -> str:
        if self.last is None:
            return "waiting"
        quiet = now - self.last - self.watchdog_s
        if quiet < 0:
            return "ok"
        if quiet < self.relax_after_s:
            return "hold"
        return "relax" if quiet < self.relax_after_s + self.ramp_s else "relaxed"

    def stiffness_scale(self, now: float) -> float:
        """1 while ok/hold/waiting, then a linear ramp to 0."""
        if self.last is None:
            return 1.0
        into = now - self.last - self.watchdog_s - self.relax_after_s
        return float(min(1.0, max(0.0, 1.0 - into / self.ramp_s)))


class BridgeServer:
    """The zenoh side of a bridge: command subscriber, sensor publisher, status, liveliness."""

    def __init__(self, session: zenoh.Session, robot: str, backend: str, status_extra=None,
                 n_joints: int | None = None):
        """n_joints: the robot's (a command for another count is refused); default the NAO's."""
        self.session, self.robot, self.backend = session, robot, backend
        self.n_joints = n_joints or NAO.n_joints
        self.keys = protocol.keys(robot)
        self._status_extra = status_extra or (lambda: {})
        self._cond = threading.Condition()
        self._command: protocol.Command | None = None
        self.received = 0
        self.rejected = 0
        self.last_error = ""
        self.seq = 0
        self._last_bytes = b""
        self._pub = control_publisher(session, self.keys["sensors"])
        self._sub = session.declare_subscriber(self.keys["command"], self._on_command)
        self._status = session.declare_queryable(self.keys["status"], self._on_status)
        self._token = session.liveliness().declare_token(self.keys["alive"])
        # the daemon's token going away (a kill closes its zenoh link at once) is the earliest
        # sign that no command will come: every bridge holds on it (daemon_gone) rather than
        # waiting for the watchdog
        self.daemon_alive = False
        self.daemon_lost = 0  # times the daemon's token went away
        self._lost_taken = 0
        self._daemon_ending = False  # the daemon said it ends its run (daemon_end)
        self._daemon_sub = session.liveliness().declare_subscriber(
            self.keys["daemon_alive"], self._on_daemon_alive, history=True)
        self._end = session.declare_queryable(self.keys["daemon_end"], self._on_daemon_end)
        self._extra = []

    # --- commands -------------------------------------------------------------------------
    def _on_command(self, sample: zenoh.Sample) -> None:
        try:
            cmd = protocol.decode_command(sample.payload.to_bytes(), self.n_joints)
        except protocol.ProtocolError as e:
            self.rejected += 1
            self.last_error = f"command refused: {e}"
            if self.rejected <= 10 or self.rejected % 1000 == 0:
                log.warning("%s (%d refused so far)", self.last_error, self.rejected)
            return
        with self._cond:
            self._command = cmd
            self.received += 1
            self._cond.notify_all()

    def _on_daemon_end(self, query: zenoh.Query) -> None:
        self._daemon_ending = True
        query.reply(query.key_expr, b"")

    def _on_daemon_alive(self, sample: zenoh.Sample) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        if self.daemon_alive and not alive:
            # held the same either way (daemon_gone); only a daemon that vanished is a warning
            self.daemon_lost += 1
            if self._daemon_ending:
                log.info("daemon ended its run")
            else:
                log.warning("daemon liveliness token gone")
        if alive:
            self._daemon_ending = False
        self.daemon_alive = alive

    def daemon_gone(self) -> bool:
        """True once for each time the daemon's token went away since the last call."""
        if self.daemon_lost == self._lost_taken:
            return False
        self._lost_taken = self.daemon_lost
        return True

    def latest(self) -> protocol.Command | None:
        with self._cond:
            return self._command

    def wait_command(self, ack: int, timeout: float) -> protocol.Command | None:
        """Block until a command answering sensor sample `ack` arrives (lockstep)."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._command is None or self._command.ack != ack:
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)
            return self._command

    # --- sensors --------------------------------------------------------------------------
    def publish(self, sensor: protocol.Sensor) -> None:
        """Stamp (next seq, monotonic time) and publish a sample."""
        self.seq += 1
        sensor.seq = self.seq
        sensor.stamp_ns = time.monotonic_ns()
        self._last_bytes = protocol.encode_sensor(sensor)
        self._pub.put(self._last_bytes)

    def republish(self) -> None:
        """Send the last sample again, same seq (lockstep heartbeat: alive, nothing new)."""
        if self._last_bytes:
            self._pub.put(self._last_bytes)

    # --- status and extra queryables -------------------------------------------------------
    def status(self) -> dict:
        return {
            "robot": self.robot,
            "backend": self.backend,
            "commands_received": self.received,
            "commands_refused": self.rejected,
            "last_error": self.last_error,
            "sensor_seq": self.seq,
            "daemon_alive": self.daemon_alive,
            "daemon_lost": self.daemon_lost,  # its token went away (an end or a loss)
            **self._status_extra(),
        }

    def _on_status(self, query: zenoh.Query) -> None:
        reply_json(query, self.status())

    def queryable(self, key: str, handler) -> None:
        """Declare a JSON queryable: handler(payload_text) -> dict, raising ValueError to refuse."""

        def on_query(query: zenoh.Query) -> None:
            text = query.payload.to_string() if query.payload is not None else ""
            try:
                reply_json(query, {"ok": True, **handler(text)})
            except ValueError as e:
                reply_json(query, {"ok": False, "error": str(e)}, ok=False)
            except Exception as e:  # a handler bug must not kill the bridge
                log.exception("query %s failed", key)
                reply_json(query, {"ok": False, "error": f"internal error: {e}"}, ok=False)

        self._extra.append(self.session.declare_queryable(key, on_query))

    def close(self) -> None:
        for ent in [self._sub, self._status, self._token, self._daemon_sub, self._end,
                    self._pub, *self._extra]:
            try:
                ent.undeclare()
            except Exception:
                pass


def parse_json_object(text: str, what: str) -> dict:
    """A JSON object payload or ValueError naming what was expected."""
    try:
        obj = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ValueError(f"{what}: payload must be a JSON object") from None
    if not isinstance(obj, dict):
        raise ValueError(f"{what}: payload must be a JSON object")
    return obj


def backoff_s(failures: int, lo: float, hi: float) -> float:
    """Reconnection delay after `failures` failed attempts in a row: lo, 2·lo, 4·lo … hi."""
    return min(hi, lo * 2.0 ** max(0, failures - 1))


class Reconnect:
    """When to try a lost robot connection again: after `failures` failed attempts in a row the
    next waits backoff_s (lo, 2·lo, 4·lo … hi); a success starts afresh."""

    def __init__(self, lo: float, hi: float):
        self.lo, self.hi = lo, hi
        self.failures, self.next_attempt = 0, 0.0

    def due(self, now: float) -> bool:
        return now >= self.next_attempt

    def failed(self, now: float) -> float:
        """Count a failure; the delay before the next attempt, s."""
        self.failures += 1
        delay = backoff_s(self.failures, self.lo, self.hi)
        self.next_attempt = now + delay
        return delay

    def succeeded(self) -> None:
        self.failures = 0

    def wait_s(self, now: float) -> float:
        return max(0.0, self.next_attempt - now)


def refuse_other_models(cfg, bridge: str) -> str:
    """'' when robot.model is the NAO, else why `bridge` (a NAO-only bridge) cannot drive it."""
    why = robots.refuse_bridge(cfg.robot.model, bridge)
    return f"bridge {bridge}: {why}" if why else ""


def stop_on_signals() -> threading.Event:
    """The event SIGTERM and SIGINT set. `serve` installs it before the session opens: a signal
    the moment the bridge's liveliness token is seen ends it cleanly, not by its default (-15)."""
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def serve(args, cfg, kind: str, backend: str, make_bridge, ready: str, describe: str,
          n_joints: int | None = None, gc_freeze: bool = False) -> int:
    """A bridge process's life, the same for every bridge: signals first (stop_on_signals),
    the session, one BridgeServer whose status carries the bridge's own, the log and ready
    lines, `bridge.run(stop)` until SIGTERM, its `safe_stop()` and `close()` where it has them,
    then the server and the session.
    `make_bridge(server)` builds the bridge; `ready` ends the "bridge KIND ready robot=R ..."
    line that tests and scripts wait on; `describe` is the log line's middle."""
    from crawld.rt import gc_guard

    robot = args.robot or cfg.robot.name
    listen = args.listen or cfg.zenoh.bridge_listen
    connect = args.connect or cfg.zenoh.listen
    stop = stop_on_signals()
    session = open_session(listen, connect, cfg.zenoh.config_file)
    holder: dict = {}
    server = BridgeServer(session, robot, backend, status_extra=lambda: holder["b"].status(),
                          n_joints=n_joints)
    bridge = holder["b"] = make_bridge(server)
    log.info("%s bridge for %s: %s, listen %s, connect %s", kind, robot, describe, listen, connect)
    print(f"bridge {kind} ready robot={robot} {ready}", flush=True)
    try:
        with gc_guard(gc_freeze):
            bridge.run(stop)
        if hasattr(bridge, "safe_stop"):
            bridge.safe_stop()
    finally:
        if hasattr(bridge, "close"):
            bridge.close()
        server.close()
        session.close()
    return 0
