"""`crawld ros2`: the gateway between the daemon's zenoh keys and ROS 2's DDS topics.

A process of its own, so the daemon's loop never touches DDS: a slow or hostile DDS peer costs
this process, not the control loop. In: /cmd_vel → cmd/vel, /crawld/mode → cmd/mode, each
relayed as a query so the daemon's refusal (with the allowed range) comes back and goes to the
log and to /diagnostics. Out: the daemon's 20 Hz state → /odom and /tf; the bridge's sensor
samples → /joint_states and /imu/data (up to 100 Hz) and, in lockstep simulation, /clock.

The gateway holds the liveliness token crawl/{robot}/alive/ros2: when it dies the daemon drops
the velocity command it relayed. While it lives, no cmd_vel for ros2.cmd_timeout_s sends vx 0,
wz 0 (ros2_control's diff-drive controller does the same).
"""

from __future__ import annotations

import json
import logging
import signal
import sys
import threading
import time
from pathlib import Path

import zenoh
from cyclonedds.core import Listener

from crawld import robots
from crawld.config import Config
from crawld.link import protocol
from crawld.link.zsession import open_session, query_json, reply_json
from crawld.ros2 import convert, dds, msgs

log = logging.getLogger("crawld.ros2")

MAX_RATE_HZ = 100.0  # /joint_states and /imu/data: the bridge's sample rate, capped here
STATE_STALE_S = 2.0  # no daemon state this long: its /diagnostics entry goes STALE
DIAG_PERIOD_S = 1.0
# The daemon answers a command at once; a loaded box has been seen taking > 0.5 s. The relay
# coalesces (the newest Twist waiting is the one sent next), so a slow answer delays, not queues.
QUERY_TIMEOUT_S = 2.0


def gateway_keys(robot: str) -> dict[str, str]:
    p = f"crawl/{robot}"
    return {"vel": f"{p}/cmd/vel", "mode": f"{p}/cmd/mode", "state": f"{p}/state",
            "alive": f"{p}/alive/ros2", "status": f"{p}/ros2/status"}


class RateCap:
    """A token bucket: passes a jittery stream at its own rate up to `hz`, never more on
    average (a fixed minimum gap would drop the late-early pairs of a 100 Hz stream)."""

    def __init__(self, hz: float, burst: float = 2.0):
        self.hz, self.burst, self.tokens, self.at = hz, burst, burst, None

    def allow(self, now: float) -> bool:
        if self.at is not None:
            self.tokens = min(self.burst, self.tokens + (now - self.at) * self.hz)
        self.at = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class Gateway:
    """The DDS participant's readers and writers and the zenoh side, for one robot."""

    def __init__(self, cfg: Config, session: zenoh.Session, robot: str, part: dds.Participant,
                 model: robots.Robot):
        self.cfg, self.session, self.robot, self.model = cfg, session, robot, model
        self.part = part  # referenced: when it goes, its Domain and every writer go with it
        self.keys, self.bkeys = gateway_keys(robot), protocol.keys(robot)
        self.timeout = cfg.ros2.cmd_timeout_s
        ns = part.ns
        self.frames = {"odom": dds.frame(ns, "odom"), "base": dds.frame(ns, "base_link"),
                       "imu": dds.frame(ns, "torso")}
        self.counts = {"cmd_vel": 0, "cmd_vel_relayed": 0, "cmd_vel_refused": 0,
                       "axes_ignored": 0, "cmd_timeouts": 0, "mode": 0, "mode_relayed": 0,
                       "mode_refused": 0, "odom": 0, "joint_states": 0, "imu": 0, "clock": 0,
                       "sensors_refused": 0}
        self.last_error: str | None = None
        self.lockstep = False  # the bridge's timing mode, from bridge/status
        self._cond = threading.Condition()
        self._twist: tuple[float, float, float] | None = None  # (vx, wz, arrival) to relay
        self._mode: str | None = None
        self._armed_at: float | None = None  # arrival of the last accepted twist (deadman)
        self._state: dict | None = None
        self._state_at = 0.0
        self._sensor_seq = -1
        self._cap = RateCap(MAX_RATE_HZ)
        self._diag_due = threading.Event()
        self.stop = threading.Event()

        self.w = {
            "odom": part.writer("odom", msgs.Odometry),
            "tf": part.writer("tf", msgs.TFMessage, "tf"),
            "joint_states": part.writer("joint_states", msgs.JointState),
            "imu": part.writer("imu/data", msgs.Imu),
            "robot_description": part.writer("robot_description", msgs.String, "latched"),
            "diagnostics": part.writer("diagnostics", msgs.DiagnosticArray),
            "clock": part.writer("clock", msgs.Clock, "clock"),
        }
        self.w["robot_description"].write(msgs.String(data=convert.robot_description(
            Path(model.urdf).read_text() if model.urdf else "")))
        self._readers = [
            part.reader("cmd_vel", msgs.Twist, Listener(on_data_available=self._on_twist)),
            part.reader("crawld/mode", msgs.String, Listener(on_data_available=self._on_mode)),
        ]
        self._ents = [
            session.declare_subscriber(self.keys["state"], self._on_state),
            session.declare_subscriber(self.bkeys["sensors"], self._on_sensor),
            session.declare_queryable(self.keys["status"], self._on_status),
            session.liveliness().declare_token(self.keys["alive"]),
        ]
        self._threads = [threading.Thread(target=self._guarded, args=(f,), name=n, daemon=True)
                         for f, n in ((self._relay_loop, "ros2-relay"),
                                      (self._house_loop, "ros2-house"))]
        for t in self._threads:
            t.start()

    def _guarded(self, loop) -> None:
        """Run loop until stop; an unexpected error is logged and the loop restarted after a
        pause, never the end of the relay (the gateway must keep running)."""
        while not self.stop.is_set():
            try:
                loop()
            except Exception:
                log.exception("%s failed; restarting it", loop.__name__)
                self.stop.wait(0.5)

    # --- refusals ----------------------------------------------------------------------------
    def _refuse(self, what: str, reason: str) -> None:
        self.counts[what] += 1
        self.last_error = reason
        n = self.counts[what]
        if n <= 10 or n % 100 == 0:  # a flood of bad input must not flood the log
            log.warning("refused (%s #%d): %s", what, n, reason)
        self._diag_due.set()

    # --- DDS in (Cyclone's listener thread: parse and hand over, never block) -----------------
    def _on_twist(self, reader) -> None:
        for t in reader.take(16):
            if not isinstance(t, msgs.Twist):
                continue  # an InvalidSample: a writer unregistered or disposed (no data)
            self.counts["cmd_vel"] += 1
            try:
                vx, wz, other = convert.twist_velocity(t)
            except convert.Refused as e:
                self._refuse("cmd_vel_refused", str(e))
                continue
            if other:
                self.counts["axes_ignored"] += 1
            with self._cond:
                self._twist = (vx, wz, time.monotonic())
                self._cond.notify_all()

    def _on_mode(self, reader) -> None:
        for s in reader.take(16):
            if not isinstance(s, msgs.String):
                continue
            self.counts["mode"] += 1
            try:
                word = convert.mode_word(s)
            except convert.Refused as e:
                self._refuse("mode_refused", str(e))
                continue
            with self._cond:
                self._mode = word
                self._cond.notify_all()

    # --- relay to the daemon (one thread: queries wait for the daemon's answer) ---------------
    def _ask(self, key: str, payload: str) -> tuple[bool, str]:
        try:
            res = query_json(self.session, key, payload, timeout=QUERY_TIMEOUT_S)
        except (TypeError, ValueError):  # an error reply that is not JSON: zenoh's own timeout
            res = None
        if res is None or (not res[0] and res[1].get("error") == "Timeout"):
            return False, f"{key}: no daemon answered within {QUERY_TIMEOUT_S:g} s"
        ok, body = res
        return ok, "" if ok else str(body.get("error", body))

    def _relay_loop(self) -> None:
        while not self.stop.is_set():
            with self._cond:
                if self._twist is None and self._mode is None:
                    wait = 0.05 if self._armed_at is None else max(
                        0.0, self._armed_at + self.timeout - time.monotonic())
                    self._cond.wait(min(wait, 0.05))
                twist, self._twist = self._twist, None
                mode, self._mode = self._mode, None
            if mode is not None:
                ok, why = self._ask(self.keys["mode"], mode)
                if ok:
                    self.counts["mode_relayed"] += 1
                else:
                    self._refuse("mode_refused", why)
            if twist is not None:
                vx, wz, at = twist
                ok, why = self._ask(self.keys["vel"], json.dumps({"vx": vx, "wz": wz}))
                if ok:
                    self.counts["cmd_vel_relayed"] += 1
                    self._armed_at = at if (vx, wz) != (0.0, 0.0) else None
                else:
                    self._refuse("cmd_vel_refused", why)
            elif self._armed_at is not None and time.monotonic() - self._armed_at > self.timeout:
                self._armed_at = None
                self.counts["cmd_timeouts"] += 1
                log.info("no cmd_vel for %g s: vx 0, wz 0", self.timeout)
                self._ask(self.keys["vel"], json.dumps({"vx": 0.0, "wz": 0.0}))

    # --- zenoh in → DDS out --------------------------------------------------------------------
    def _stamp(self, sim_time: float | None) -> float:
        """Sim time in lockstep (use_sim_time, with /clock), else the wall clock (ROS time)."""
        return sim_time if self.lockstep and sim_time is not None else time.time()

    def _on_state(self, sample: zenoh.Sample) -> None:
        try:
            st = json.loads(sample.payload.to_bytes())
        except (json.JSONDecodeError, UnicodeDecodeError):
            return
        if not isinstance(st, dict):
            return
        self._state, self._state_at = st, time.monotonic()
        odom = st.get("odom")
        if not isinstance(odom, dict):
            return  # a daemon without odometry: no /odom, /tf (nothing to make up)
        try:
            t = self._stamp((st.get("sensors") or {}).get("sim_time"))
            f = self.frames
            od = convert.odometry(odom, t, f["odom"], f["base"])
            tf = convert.transform(odom, t, f["odom"], f["base"])
        except (KeyError, TypeError, ValueError) as e:
            log.warning("state odom unusable: %s", e)
            return
        self.w["odom"].write(od)
        self.w["tf"].write(tf)
        self.counts["odom"] += 1

    def _on_sensor(self, sample: zenoh.Sample) -> None:
        try:
            s = protocol.decode_sensor(sample.payload.to_bytes(), self.model.n_joints)
        except protocol.ProtocolError:
            self.counts["sensors_refused"] += 1
            return
        if s.seq == self._sensor_seq:
            return  # a lockstep heartbeat: the same sample again
        self._sensor_seq = s.seq
        if self.lockstep:
            self.w["clock"].write(convert.clock(s.sim_time))
            self.counts["clock"] += 1
        if not self._cap.allow(time.monotonic()):
            return
        t = self._stamp(s.sim_time)
        self.w["joint_states"].write(convert.joint_state(self.model.names, s.q, s.dq, t))
        self.w["imu"].write(convert.imu(s.imu_angle, s.gyro, s.acc, t, self.frames["imu"]))
        self.counts["joint_states"] += 1
        self.counts["imu"] += 1

    # --- diagnostics, the bridge's timing mode, status -----------------------------------------
    def report(self) -> dict:
        return {**self.counts, "last_error": self.last_error, "lockstep": self.lockstep,
                "cmd_timeout_s": self.timeout}

    def _house_loop(self) -> None:
        next_poll = 0.0
        while not self.stop.is_set():
            now = time.monotonic()
            if now >= next_poll:
                next_poll = now + DIAG_PERIOD_S
                try:
                    res = query_json(self.session, self.bkeys["status"], timeout=0.5)
                except (TypeError, ValueError):  # (as in _ask)
                    res = None
                if res and res[0]:
                    self.lockstep = res[1].get("mode") == "lockstep"
            stale = time.monotonic() - self._state_at > STATE_STALE_S
            sim = (self._state or {}).get("sensors") or {}
            self.w["diagnostics"].write(convert.diagnostics(
                self._state, self.report(), self._stamp(sim.get("sim_time")), self.robot, stale))
            self._diag_due.wait(DIAG_PERIOD_S)
            if self._diag_due.is_set():
                self._diag_due.clear()
                self.stop.wait(0.1)  # refusals in a burst: one report per 0.1 s at most

    def _on_status(self, query: zenoh.Query) -> None:
        reply_json(query, {"robot": self.robot, **self.report()}, key=self.keys["status"])

    def close(self) -> None:
        self.stop.set()
        self._diag_due.set()
        with self._cond:
            self._cond.notify_all()
        for t in self._threads:
            t.join(2.0)
        if self._armed_at is not None:  # leaving while relaying motion: stop it first
            self._ask(self.keys["vel"], json.dumps({"vx": 0.0, "wz": 0.0}))
        for e in self._ents:
            try:
                e.undeclare()
            except Exception:
                pass


def main(args, cfg: Config) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    robot = args.robot or cfg.robot.name
    try:
        domain, ns = dds.domain_id(args.domain), dds.namespace(args.namespace)
    except dds.Ros2Error as e:
        print(f"crawld ros2: {e}", file=sys.stderr)
        return 2
    connect = args.connect or cfg.zenoh.connect or [*cfg.zenoh.listen, *cfg.zenoh.bridge_listen]
    session = open_session((), connect, cfg.zenoh.config_file)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    gw = Gateway(cfg, session, robot, dds.Participant(domain, ns), robots.get(cfg.robot.model))
    log.info("ros2 gateway %s: domain %d, namespace %r, connect %s, CYCLONEDDS_URI %s", robot,
             domain, ns, connect, "from the environment" if dds.user_config() else "loopback")
    print(f"crawld ros2 ready robot={robot} domain={domain} namespace={ns or '/'}", flush=True)
    try:
        stop.wait()
    finally:
        gw.close()
        session.close()
    return 0

