"""The control daemon (`crawld run` starts one: crawld.daemon.run). The loop owns time; zenoh
callbacks only parse and hand over.

Each tick: latest sensor sample → Controller.update → slew/limit-checked command published to
the bridge. Realtime: absolute deadlines (crawld.daemon.loop.Ticker). Lockstep (sim): one tick per new
sensor sample, dt = the control period, like ROS's use_sim_time.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time

import numpy as np
import zenoh

from crawld.daemon import commands
from crawld.link import protocol
from crawld.config import Config
from crawld.daemon.controller import Controller
from crawld.daemon.loop import ExternalTicker, Ticker, robot_dt
from crawld.daemon.notify import Notifier
from crawld.link.zsession import control_publisher, reply_json

log = logging.getLogger("crawld.daemon")

CMD_FIELDS = ("speed", "turn", "gait", "mode", "vel")
LOCKSTEP_TIMEOUT_S = 2.0
# status and the 20 Hz state message reuse the loop's percentiles up to this old: each costs
# ≈ 3.6 ms of CPU over the 65 536-tick rings (counts and maxima stay live)
STATUS_PCT_AGE_S = 1.0
STATE_CATCH_UP_S = 0.5  # how late the state publication may fall and still catch up, s


def daemon_keys(robot: str) -> dict[str, str]:
    p = f"crawl/{robot}"
    return {
        **{f: f"{p}/cmd/{f}" for f in CMD_FIELDS},
        "status": f"{p}/status",
        "state": f"{p}/state",
        "alive": f"{p}/alive/daemon",
        "ros2_alive": f"{p}/alive/ros2",  # `crawld ros2`'s token (crawld/ros2/gateway.py)
    }


class Daemon:
    """Zenoh interface + control loop around a Controller.

    `link` in place of a session: the in-process link (crawld.link.inproc), lockstep only. Its
    `put` takes the command bytes and its `next_sample()` returns the sample bytes that answer
    them; no zenoh entity is declared (no status, state or cmd keys: `handle` is the way in)."""

    def __init__(self, cfg: Config, session: zenoh.Session | None, robot: str,
                 lockstep: bool = False, telemetry=None, rng: np.random.Generator | None = None,
                 link=None):
        if (session is None) == (link is None):
            raise ValueError("Daemon: a zenoh session or an in-process link, one of the two")
        if link is not None and not lockstep:
            raise ValueError("Daemon: the in-process link is lockstep only")
        self.cfg, self.session, self.robot, self.lockstep = cfg, session, robot, lockstep
        self.link = link
        self.period = 1.0 / cfg.loop.rate_hz
        self.ctl = Controller(cfg, rng)
        self.lock = threading.Lock()
        self.keys, self.bkeys = daemon_keys(robot), protocol.keys(robot)
        self.telemetry = telemetry
        self.ticker = ExternalTicker(cfg.loop.rate_hz, None) if lockstep else Ticker(
            cfg.loop.rate_hz, cfg.loop.spin_us)
        self.notifier = Notifier()
        if telemetry is not None and isinstance(self.ticker, Ticker):
            telemetry.gate = self.ticker.quiet_gate()
        self.on_tick = []  # hooks f(daemon, sensor, q, stiffness) — `crawld sim` records here
        self._cond = threading.Condition()
        self._sensor: protocol.Sensor | None = None
        self._sensor_at = 0.0  # monotonic s of the last sample
        self._bridge_alive = False
        self.ros2_alive = False  # a `crawld ros2` gateway's token is seen
        self.sensors_refused = 0
        self.samples = 0  # accepted sensor samples: their rate is the bridge's, as it arrives
        self.cmd_seq = 0
        self._last_cmd = b""  # the last command's bytes, sent again to a lockstep heartbeat
        self.commands_resent = 0
        self._robot_t: float | None = None  # robot time of the sample last ticked on
        self._last = None  # (targets, stiffness) of the last update
        self._ticked_at = 0.0  # monotonic s of the last realtime tick's wake
        self._compute_ns = 0
        self._mode_seen, self.mode_since = self.ctl.mode, time.monotonic()
        self.stop = threading.Event()
        self.stalled = False
        self._state_thread: threading.Thread | None = None
        self._closed = threading.Event()  # ends the state thread (stop alone may be re-armed)
        self._writer = protocol.CommandWriter(self.ctl.robot.n_joints)
        if link is not None:
            self._pub, self._state_pub, self._ents = link, None, []
            return
        self._pub = control_publisher(session, self.bkeys["command"])
        self._state_pub = session.declare_publisher(self.keys["state"])
        self._ents = [
            session.declare_subscriber(self.bkeys["sensors"], self._on_sensor),
            session.liveliness().declare_subscriber(self.bkeys["alive"], self._on_bridge_alive,
                                                    history=True),
            session.declare_queryable(self.keys["status"], self._on_status),
            session.liveliness().declare_token(self.keys["alive"]),
            # history: a gateway up before this daemon (or before the link) is seen too
            session.liveliness().declare_subscriber(self.keys["ros2_alive"], self._on_ros2_alive,
                                                    history=True),
        ]
        for f in CMD_FIELDS:
            self._ents.append(session.declare_subscriber(self.keys[f], self._cmd_put(f)))
            self._ents.append(session.declare_queryable(self.keys[f], self._cmd_query(f)))

    # --- zenoh callbacks (never touch the robot; only parse and hand over) ----------------
    def _on_sensor(self, sample: zenoh.Sample) -> None:
        self._accept(sample.payload.to_bytes())

    def _accept(self, buf: bytes) -> None:
        """A sample's bytes, from either link: decoded, checked and handed to the loop."""
        try:
            s = protocol.decode_sensor(buf, self.ctl.robot.n_joints)
        except protocol.ProtocolError as e:
            self.sensors_refused += 1
            if self.sensors_refused <= 10:
                log.warning("sensor sample refused: %s", e)
            return
        with self._cond:
            self._sensor, self._sensor_at = s, time.monotonic()
            self.samples += 1
            self._cond.notify_all()

    def _on_bridge_alive(self, sample: zenoh.Sample) -> None:
        self._bridge_alive = sample.kind == zenoh.SampleKind.PUT
        if not self._bridge_alive:
            log.warning("bridge liveliness token gone")
            with self._cond:
                self._sensor = None
                self._cond.notify_all()

    def _on_ros2_alive(self, sample: zenoh.Sample) -> None:
        """The ROS 2 gateway relays cmd_vel as cmd/vel: when its token goes (killed, frozen
        past the lease) its last velocity must not drive on, so the velocity command drops to
        vx 0, wz 0, as the gateway's own cmd_vel timeout would have."""
        self.ros2_alive = sample.kind == zenoh.SampleKind.PUT
        if sample.kind == zenoh.SampleKind.DELETE:
            log.warning("ros2 gateway's liveliness token gone: velocity command dropped")
            self.handle("vel", b'{"vx": 0, "wz": 0}')

    def handle(self, field: str, raw: bytes) -> tuple[bool, dict]:
        try:
            value = commands.parse(field, raw, self.cfg.commands, self.cfg.turn)
            with self.lock:
                new = self.ctl.command(field, value)
                self._note_mode()
        except commands.CommandError as e:
            log.info("refused %s: %s", field, e)
            return False, {"ok": False, "error": str(e)}
        return True, {"ok": True, **new}

    def _note_mode(self) -> None:
        """Remember when the mode last changed (CLOCK_MONOTONIC, reported in status)."""
        if self.ctl.mode != self._mode_seen:
            self._mode_seen, self.mode_since = self.ctl.mode, time.monotonic()

    def _cmd_put(self, field):
        def on_put(sample: zenoh.Sample) -> None:
            self.handle(field, sample.payload.to_bytes())
        return on_put

    def _cmd_query(self, field):
        def on_query(query: zenoh.Query) -> None:
            raw = query.payload.to_bytes() if query.payload is not None else b""
            ok, reply = self.handle(field, raw)
            reply_json(query, reply, ok)
        return on_query

    def status(self) -> dict:
        with self.lock:
            snap = self.ctl.snapshot()
            snap["mode_since"] = self.mode_since
        age = (time.monotonic() - self._sensor_at) * 1000 if self._sensor_at else None
        connected = self._sensor is not None and age is not None and (
            age <= self.cfg.daemon.bridge_timeout_ms)
        return {
            "robot": self.robot,
            **snap,
            "bridge": {"connected": connected, "age_ms": None if age is None else round(age, 1),
                       "alive": self._bridge_alive, "samples": self.samples,
                       "sensors_refused": self.sensors_refused,
                       "commands_resent": self.commands_resent},
            "loop": self.ticker.summary(STATUS_PCT_AGE_S),
            "sensors": self._sensor_view(),
            "ros2_alive": self.ros2_alive,
            "telemetry_drops": getattr(self.telemetry, "drops", 0),
        }

    def _sensor_view(self) -> dict | None:
        """The last measured sample, for status (joint order: crawld.robots.Robot.names)."""
        s = self._sensor
        if s is None:
            return None
        return {"seq": s.seq, "sim_time": round(s.sim_time, 4), "q": s.q.round(4).tolist(),
                "stiffness": s.stiffness.round(3).tolist(),
                "imu_angle": s.imu_angle.round(4).tolist(),
                # null for a backend without a battery (HAS_BATTERY unset): not a made-up full one
                "battery": round(s.battery, 3) if s.has & protocol.HAS_BATTERY else None,
                "charging": s.charging if s.has & protocol.HAS_CHARGING else None}

    def _on_status(self, query: zenoh.Query) -> None:
        # on our own key: a fleet's wildcard query (crawl/*/status) gets one reply per robot
        reply_json(query, self.status(), key=self.keys["status"])

    def _state_loop(self) -> None:
        from crawld.rt import helper_priority, leave_realtime

        # started by the loop thread: not its SCHED_FIFO or CPU, the helpers' policy instead
        leave_realtime(helper_priority(self.cfg.loop))
        period = 1.0 / self.cfg.daemon.state_hz
        deadline = time.monotonic()
        # on deadlines, not a full period after each publish (that ran at 18.7-19.1 of 20 Hz);
        # late publishes catch up (a loaded box still gives state_hz over any second, which
        # /odom's ≥ 20 Hz relies on: starting afresh after each late one gave 19.2), but one
        # more than STATE_CATCH_UP_S late starts afresh rather than bursting
        while True:
            deadline, now = deadline + period, time.monotonic()
            if deadline < now - STATE_CATCH_UP_S:
                deadline = now
            if self._closed.wait(max(0.0, deadline - now)):
                break
            st = self.status()
            with self.lock:
                st["cpg"] = {"x": self.ctl.cpg.x.round(4).tolist(), "y": self.ctl.cpg.y.round(4).tolist()}
                q = self.ctl.q_cmd
                st["targets"] = None if q is None else q.round(4).tolist()
                transitions, self.ctl.transitions = self.ctl.transitions, []
            st["transitions"] = [{"from": a, "to": b, "why": w} for a, b, w in transitions]
            self._state_pub.put(json.dumps(st))
            for a, b, w in transitions:
                if self.telemetry is not None:
                    self.telemetry.event(f"mode {a} → {b}: {w}")
            self.notifier.status(f"mode={st['mode']} jitter_p99_us={st['loop']['jitter_us']['p99']}")

    # --- the control loop -----------------------------------------------------------------
    def _next_sensor(self, last_seq: int) -> protocol.Sensor | None:
        """Lockstep: wait for a sample newer than last_seq (None on bridge timeout). Sim time
        is virtual here, so a busy machine may delay a step: allow at least LOCKSTEP_TIMEOUT_S
        (a dead bridge is still seen at once through its liveliness token)."""
        if self.link is not None:  # in process: the bridge steps now, on our last command
            buf = self.link.next_sample()
            if buf is not None:
                self._accept(buf)
            s = self._sensor
            return None if s is None or s.seq == last_seq else s
        timeout = max(self.cfg.daemon.bridge_timeout_ms / 1000.0, LOCKSTEP_TIMEOUT_S)
        deadline = time.monotonic() + timeout
        seen = self.samples
        with self._cond:
            while self._sensor is None or self._sensor.seq == last_seq:
                if self.samples != seen and self._last_cmd:
                    # the bridge sent its sample again (its lockstep heartbeat): it has not
                    # got our answer, lost in a link flap, so both would wait for ever
                    seen = self.samples
                    self._pub.put(self._last_cmd)
                    self.commands_resent += 1
                left = deadline - time.monotonic()
                if left <= 0 or self.stop.is_set():
                    return None
                self._cond.wait(min(left, 0.05))
            return self._sensor

    def tick(self, s: protocol.Sensor | None) -> None:
        if self.stalled:  # test hook: a hung loop (systemd's watchdog must notice)
            self.stop.wait()
            return
        t0 = time.perf_counter_ns()
        if s is None:
            if self.ctl.last_sensor is not None or self.ctl.mode != "fault":
                with self.lock:
                    if self.ctl.last_sensor is not None:
                        self.ctl.sensor_lost()
                        self._note_mode()
        else:
            dt = robot_dt(self._robot_t, s.sim_time, self.period)
            self._robot_t = s.sim_time
            with self.lock:
                if dt > 0 or self._last is None:
                    self._last = self.ctl.update(s, dt)
                # else the same sample again (a tick ahead of the bridge): the same targets
                q, stiff = self._last
                self._note_mode()
            t1 = time.perf_counter_ns()
            self.cmd_seq += 1
            buf = self._writer.encode(self.cmd_seq, time.monotonic_ns(), s.seq, q, stiff)
            t2 = time.perf_counter_ns()
            self._pub.put(buf)
            self._last_cmd = buf
            t3 = time.perf_counter_ns()
            for hook in self.on_tick:
                hook(self, s, q, stiff)
            if self.telemetry is not None:
                self._log_telemetry(s, q)
            t4 = time.perf_counter_ns()
            self.ticker.stats.record_parts(t1 - t0, t2 - t1, t3 - t2, t4 - t3)
        self._compute_ns = time.perf_counter_ns() - t0
        self.ticker.compute(self._compute_ns)
        self.notifier.watchdog_tick(time.monotonic_ns())

    def _log_telemetry(self, s: protocol.Sensor, q: np.ndarray) -> None:
        from crawld.telemetry.stream import TickRecord

        c, tk = self.ctl, self.ticker
        jitter = (tk.wake_ns - tk.deadline_ns) / 1000.0 if isinstance(tk, Ticker) else 0.0
        self.telemetry.log(TickRecord(
            tick=self.ticker.ticks, t=s.sim_time, x=c.cpg.x.copy(), y=c.cpg.y.copy(),
            q_target=q.copy(), q_meas=s.q, imu=s.imu_angle, pose=s.pose, pose_valid=s.pose_valid,
            speed_cmd=c.speed_cmd, turn_cmd=c.turn_cmd, speed=c.speed, turn=c.turn,
            jitter_us=jitter, compute_us=self._compute_ns / 1000.0, mode=c.mode,
            temperature=s.temperature if s.has & protocol.HAS_TEMPERATURE else None,
            steering=(math.degrees(c.estimator.heading), math.degrees(c.estimator.heading_mean),
                      c.steering.rate_cmd, math.degrees(c.estimator.rate_mean), c.steering.u)))

    def run(self, until=None) -> None:
        """Tick until stop is set (or until(daemon) returns True)."""
        if self._state_thread is None and self.session is not None:  # state goes out on zenoh
            self._state_thread = threading.Thread(target=self._state_loop, name="crawld-state",
                                                  daemon=True)
            self._state_thread.start()
            self.notifier.ready()
        timeout = self.cfg.daemon.bridge_timeout_ms / 1000.0
        last_seq = -1
        while not self.stop.is_set() and not (until and until(self)):
            if self.lockstep:
                s = self._next_sensor(last_seq)
                if s is not None:
                    last_seq = s.seq
                    self.ticker.tick()
            else:
                self.ticker.wait()
                now = time.monotonic()
                s = self._fresh_sensor(timeout, now - self._ticked_at if self._ticked_at else 0.0)
                self._ticked_at = now
            self.tick(s)

    def _fresh_sensor(self, timeout: float, since_tick: float) -> protocol.Sensor | None:
        """The last sample, or None once it is older than timeout. A stale one after a gap in
        our own ticking is our stall (SIGSTOP, a GC pause, a starved CPU), not the bridge's: the
        bridge's samples of that time are still queued behind us, so they get as long as the gap
        (one period at least) to arrive before the bridge is called lost."""
        def fresh() -> bool:
            return self._sensor is not None and time.monotonic() - self._sensor_at <= timeout

        with self._cond:
            if self._sensor is not None and not fresh():
                # (a liveliness loss meanwhile sets it None: that ends the wait at once)
                self._cond.wait_for(lambda: self._sensor is None or fresh(),
                                    max(self.period, since_tick - self.period))
                if not fresh():
                    self._sensor = None
            return self._sensor

    def shutdown(self, rest_timeout: float | None = None) -> None:
        """SIGTERM path: rest (lie down, stiffness off), then stop; waits at most the rest's
        own duration and a margin, and not at all once the bridge is lost (no robot is left to
        lie down: a bridge stopped with its daemon, as `systemctl stop` of both may do, held
        the exit for the whole rest time)."""
        self.notifier.stopping()
        if rest_timeout is None:
            d = self.cfg.daemon
            rest_timeout = d.rest_s + d.rest_relax_s + 2.0
        if self.ctl.last_sensor is not None:
            with self.lock:
                try:
                    self.ctl.command("mode", "rest")
                except commands.CommandError:
                    pass
            end = time.monotonic() + rest_timeout
            self.stop.clear()
            self.run(until=lambda d: d.ctl.rested or d.ctl.last_sensor is None
                     or time.monotonic() > end)
        self.stop.set()

    def close(self) -> None:
        self.stop.set()
        self._closed.set()
        self._tell_bridge_the_end()
        for e in self._ents:
            try:
                e.undeclare()
            except Exception:
                pass
        if self.telemetry is not None:
            self.telemetry.close()

    def _tell_bridge_the_end(self, timeout: float = 0.5) -> None:
        """Before the token goes: a query the bridge answers, so that it takes the token's
        end for a deliberate one (a daemon that vanishes gives it no such notice). Waited for,
        not just put: the liveliness undeclaration may overtake a put on another priority."""
        try:
            for _ in self.session.get(self.bkeys["daemon_end"], timeout=timeout):
                pass
        except Exception as e:  # the end goes on regardless; the bridge then warns
            log.debug("no end notice to the bridge: %s", e)
