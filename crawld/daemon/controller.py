"""The daemon's brain, without I/O: state machine + CPG + extended map + safety limits.

One `update(sensor, dt)` per control tick returns joint targets and stiffness (the
ros2_control read → update → write middle). Commands come in through `command()`, which
validates against the current state and either applies or raises CommandError (state
unchanged). Time is the tick's dt: the robot clock's advance in whole periods (daemon.robot_dt).

Modes: idle → posture → crawling ⇄ paused → resting; fault (bridge lost, fallen) from anywhere.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from crawld.core import extended, gaits, keyframes, safety, tick, turning
from crawld import robots
from crawld.robots import Robot
from crawld.core.grip import GripMonitor
from crawld.core.protect import Protection
from crawld.core.heading import GaitCycle, HeadingEstimator, calibrated, window_s
from crawld.core.saturation import SaturationMonitor
from crawld.core.steering import Steering
from crawld.daemon.commands import CommandError
from crawld.daemon.odom import OdomTracker
from crawld.config import Config
from crawld.core.cpg import Cpg
from crawld.link.protocol import Sensor

log = logging.getLogger("crawld.controller")

MODES = ("idle", "posture", "crawling", "paused", "resting", "fault")
FALL_HOLD_S = 0.5  # after a fall: hold the joints this long, then relax
FALL_RELAX_S = 1.0
UPRIGHT_MARGIN = 0.5  # upright again only within half the fall limits (hysteresis)
LIMP = 0.05  # stiffness at or below which a joint is treated as limp
HELD_RAD = 1e-4  # a target moving less than this per tick is held (the gyro may learn its bias)


def _ramp(value: float, target: float, rate: float, dt: float) -> float:
    step = rate * dt
    return min(target, value + step) if target > value else max(target, value - step)


class Controller:
    def __init__(self, cfg: Config, rng: np.random.Generator | None = None,
                 robot: Robot | None = None):
        """robot: the one to drive (default: config robot.model's folder, crawld.robots)."""
        self.cfg = cfg
        self.robot = robot = robot or robots.get(cfg.robot.model)
        self.posture = robot.crawl()
        # the crawl's stiffness, every tick: one read-only array (inside [0, 1] by construction)
        self._full = np.ones(robot.n_joints)
        self._full.flags.writeable = False
        self.cpg = Cpg(cfg.cpg, cfg.feedback, rng=rng or np.random.default_rng(cfg.sim.seed))
        self.mode, self.fault = "idle", ""
        self.speed_cmd, self.turn_cmd, self.gait = 1.0, 0.0, cfg.cpg.gait
        self.speed, self.turn, self.engage = 0.0, 0.0, 0.0  # ramped values in effect
        self._k_from = self._k_to = gaits.coupling(self.gait, cfg.cpg.k)
        self._blend = 1.0
        self.cpg.set_coupling(*self._k_to)
        self.q_cmd: np.ndarray | None = None
        self.stiff_cmd = np.zeros(robot.n_joints)
        self._t_mode = 0.0  # seconds in the current mode
        self._from_q = self._from_s = None
        self._after_posture = "crawling"
        self.rested = False
        self.transitions: list[tuple[str, str, str]] = []  # (from, to, why) not yet published
        self.last_sensor: Sensor | None = None
        self.estimator = HeadingEstimator(cfg.imu, 1.0 / cfg.loop.rate_hz)
        self.steering = Steering(cfg.turn)
        # steering_saturated: the set-point not reached over a window (the gyro, the effort's bound)
        self.reach = SaturationMonitor(cfg.turn.saturation_window_s)
        self.cycle = GaitCycle()  # LArm's stance onsets: the heading window, the grip's cycles
        self.odom = OdomTracker.of(robot, cfg)  # None: the robot has no contact_points
        self.protect = Protection(cfg.protect, robot.names)  # heat, battery: slow, rest, fault
        self._moving = False  # did the last tick move the joint targets?
        # The crawling tick's compiled map and limits (crawld.core.tick) and what it writes into.
        # Its parameters are read from cfg.extended here: the config is fixed for our life.
        self._map = self._map_plain = tick.map_params(cfg.extended, robot.role_sign)
        self._posture_plain = self.posture
        g = cfg.grip  # the lifted map and posture, built once: switching in costs nothing
        self._map_lift = tick.map_params(cfg.extended.model_copy(update={
            "knee_lift_roll": g.lift_roll, "knee_lift_knee": g.lift_knee, "knee_lift_tau": g.lift_tau}),
            robot.role_sign)
        self._posture_lift = self.posture.copy()
        if np.all(robot.role_sign[extended.HIP_PITCH] > 0):  # grip.hip_pitch is a NAO angle:
            self._posture_lift[robot.map_index[extended.HIP_PITCH]] = g.hip_pitch  # others keep theirs
        self.grip, self.knee_lift = GripMonitor(cfg.grip), False  # knee lift on demand
        self._joints = robot.map_index
        self._out = tick.Buffers(robot.n_joints)
        self._x_meas = np.zeros(4)
        self._cp = tick.cpg_params(cfg.cpg, cfg.feedback)  # crawl_step's CPG slots
        self._m = np.zeros(8)  # crawl_step's per-tick map inputs (tick.M_*)
        self._slew = safety.SlewSteps(robot)  # safety.slew_step per (dt, slew_scale)
        tick.warm_up(self.posture, self._map, self._joints, robot.lower, robot.upper, self._cp)

    # --- state ---------------------------------------------------------------------------
    def _enter(self, mode: str, why: str) -> None:
        if mode != self.mode:
            log.info("mode %s → %s (%s)", self.mode, mode, why)
            self.transitions.append((self.mode, mode, why))
        self.mode, self._t_mode = mode, 0.0
        if mode == "posture":  # a new start: the floor is judged afresh
            self.grip.reset()
            if self.knee_lift:
                self._set_knee_lift(False)
        s = self.last_sensor
        self._from_q = self.q_cmd.copy() if self.q_cmd is not None else (
            s.q.copy() if s is not None else self.posture.copy())
        self._from_s = self.stiff_cmd.copy()
        if mode == "resting":
            self.rested = False

    def set_fault(self, reason: str) -> None:
        if self.mode != "fault" or self.fault != reason:
            self.fault = reason
            self._enter("fault", reason)

    def upright(self) -> str:
        """'' when the robot may start, else why not."""
        s = self.last_sensor
        if s is None:
            return "no sensor sample from the bridge yet"
        # Lying on the belly (the rest posture) is a posture to start from: `start` gets up. Not
        # straight after a fall, though: a fallen robot lands prone as often as not, limbs
        # anywhere; `rest` (relax where it lies) and then `start` gets up from there.
        lying = self.fault != "fallen"
        why = safety.fallen(s.imu_angle, self.cfg.safety, UPRIGHT_MARGIN, lying=lying)
        return f"robot not back in posture: {why}" if why else ""

    # The keyframes one entry into resting or posture plays, chosen once per entry from the
    # robot as it was then (_enter makes a fresh _from_q, which is what marks a new entry).
    _plan_for: np.ndarray | None = None
    _plan_kind, _plan_frames = "", None

    def _plan(self) -> tuple[str, list | None]:
        """(kind, [(posture, seconds)]) of this entry: crawld.core.keyframes.entry_plan."""
        if self._plan_for is not self._from_q:
            self._plan_for, s = self._from_q, self.last_sensor
            kind, frames = self._plan_kind, self._plan_frames = keyframes.entry_plan(
                self.mode, None if s is None else s.imu_angle, self.robot.rest, self.robot.getup,
                self.cfg.safety, self.cfg.daemon)
            if kind:
                log.info("%s: %s over %.1f s", self.mode, kind, sum(f[1] for f in frames))
        return self._plan_kind, self._plan_frames

    # --- commands ------------------------------------------------------------------------
    def command(self, field: str, value) -> dict:
        """Apply a validated command value, or raise CommandError (nothing changes)."""
        if field == "speed":
            self.speed_cmd = value
        elif field == "turn":
            self.turn_cmd = value
            self._steer_command()
        elif field == "vel":
            was = self.turn_cmd
            self.speed_cmd, self.turn_cmd, vx, wz = value
            # cmd/vel is a stream (ROS publishes cmd_vel at 10-20 Hz, `crawld ros2` relays each):
            # only a switch between holding a heading and tracking a rate restarts the steering
            # loop; a repeated or new rate keeps its reference and integral (restarted on every
            # message, the loop never got past its feed-forward: 0.39 of the rate asked)
            if (was == 0.0) != (self.turn_cmd == 0.0):
                self._steer_command()
            return {"speed": self.speed_cmd, "turn": self.turn_cmd, "vx": vx, "wz": wz,
                    "gait": self.gait, "mode": self.mode}
        elif field == "gait":
            if value != self.gait:
                self._k_from = self._current_coupling()
                self._k_to = gaits.coupling(value, self.cfg.cpg.k)
                self._blend = 0.0
                self.gait = value
        elif field == "mode":
            self._mode_command(value)
        return {"speed": self.speed_cmd, "turn": self.turn_cmd, "gait": self.gait,
                "mode": self.mode}

    def _steer_command(self) -> None:
        """turn 0 holds the heading the robot has as the command comes; else track the rate."""
        h = math.degrees(self.estimator.heading_mean)
        self.steering.command(h if self.turn_cmd == 0 else None)

    def _mode_command(self, verb: str) -> None:
        if verb == "start" and (why := self.protect.refuse_start()):
            raise CommandError(f"mode: cannot start, {why}")
        if verb == "rest":
            if self.mode == "fault" and self.last_sensor is None:
                raise CommandError("mode: cannot rest, no bridge connected")
            self.fault = ""
            self._enter("resting", "rest command")
            return
        if self.mode == "fault":
            if self.fault == "bridge lost" and self.last_sensor is None:
                raise CommandError(f"mode: cannot {verb}, fault: bridge lost")
            why = self.upright()
            if why:
                raise CommandError(f"mode: cannot {verb}, fault {self.fault}: {why}")
            self.fault = ""
        elif self.last_sensor is None:
            raise CommandError(f"mode: cannot {verb}, no sensor sample from the bridge yet")
        target = "crawling" if verb == "start" else "paused"
        if (not self.robot.getup and self.mode not in ("crawling", "paused", "posture")
                and safety.prone(self.last_sensor.imu_angle, self.cfg.safety)):
            raise CommandError(f"mode: cannot {verb} lying prone: {self.robot.no_getup}")
        if verb == "start" and self.mode != "crawling":
            s = self.last_sensor
            if safety.prone(s.imu_angle, self.cfg.safety):
                # lying at ~90° pitch the heading is ill-defined (the torso's x axis points at
                # the floor): hold the one it has once up and crawling instead
                self.steering.command(None)
            else:
                self._steer_command()  # a start at turn 0 holds the heading from before it
        if self.mode in ("crawling", "paused"):
            self._enter(target, f"{verb} command")
        elif self.mode == "posture":
            self._after_posture = target
        else:
            self._after_posture = target
            self._enter("posture", f"{verb} command")

    # --- the tick ------------------------------------------------------------------------
    def _current_coupling(self):
        b = keyframes.smooth(self._blend)
        return tuple((1 - b) * f + b * t for f, t in zip(self._k_from, self._k_to))

    def sensor_lost(self) -> None:
        if self.mode != "fault" or self.fault != "bridge lost":
            self.set_fault("bridge lost")
        self.last_sensor = None

    def update(self, s: Sensor, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """One tick: (joint targets, stiffness), limited. Both arrays belong to the controller
        (preallocated, reused: no allocation per tick) and hold until the update after next;
        copy them to keep them longer. Do not write into them."""
        cfg = self.cfg
        prev = self.last_sensor
        # Robot time going backwards: the robot side started again under us (sim reset). What
        # we held or relaxed was for the old one: take the new one as it is, as on a first sample.
        first = prev is None or s.sim_time < prev.sim_time
        if prev is not None and first and self.mode != "idle":
            self.set_fault("robot restarted")
        self.last_sensor = s
        if self.q_cmd is None or first:
            self.q_cmd, self.stiff_cmd = s.q.copy(), s.stiffness.copy()
            self._from_q, self._from_s = self.q_cmd.copy(), self.stiff_cmd.copy()
        self._t_mode += dt
        est = self.estimator
        # the bias is learned only while we hold the joints where they are (idle, a posture
        # reached, paused): while a posture is being played the torso turns for real
        held = self.mode != "crawling" and not self._moving
        window = self._window(dt)
        est.update(s.gyro, s.imu_angle, held and est.still(s.dq, s.gyro), window,
                   max(1, round(dt / est.dt)))
        if self._blend < 1.0:
            self._blend = min(1.0, self._blend + dt / cfg.commands.gait_blend_s)
            self.cpg.set_coupling(*self._current_coupling())

        # Lying down, lying prone and getting up expect the torso on the ground and pitch beyond
        # the crawl's limit; the lateral tilt limit holds throughout (a robot already fallen
        # when `rest` came is only relaxed).
        kind = self._plan()[0] if self.mode in ("posture", "resting") else ""
        if self.mode in ("posture", "crawling", "paused", "resting") and kind != "fallen":
            why = safety.fallen(s.imu_angle, cfg.safety, lying=kind in ("lower", "prone", "getup"))
            if not why and self.mode in ("crawling", "paused") and cfg.safety.contact_fall and (
                    s.contact("Torso") or s.contact("Head")):
                why = "torso or head touches the ground"
            if why:
                self.set_fault("fallen")
                log.warning("fall: %s", why)
        if act := self.protect.update(s, self.mode, self.rested):  # fault now, or rest, then fault
            self.set_fault(self.protect.reason) if act == "fault" else self._enter(
                "resting", self.protect.reason)

        self._ramps(dt)
        out, max_step = self._out.other_than(self.q_cmd), self._slew(dt, cfg.safety.slew_scale)
        if self.mode in ("crawling", "paused"):
            # the CPG drives the joints: map, blend, range and slew in one kernel
            self._cpg_command(s, dt, max_step, out)
            stiff = self._full
        else:
            self.reach.update(dt, False, 0.0, 0.0, False)  # not steering: nothing to reach
            q, stiff = self._targets(s, dt)
            tick.limit(q, self.q_cmd, max_step, self.robot.lower, self.robot.upper, out)
            stiff = np.clip(stiff, 0.0, 1.0)
        if self.mode != "crawling":  # only then may the gyro learn its bias (held joints)
            self._moving = bool(np.max(np.abs(out - self.q_cmd)) > HELD_RAD)
        if self.odom is not None:  # the stance limbs' kinematics (the CPG's phase now), the gyro
            self.odom.update(s, self.cpg, self.mode == "crawling", est.heading, window)
        self.q_cmd, self.stiff_cmd = out, stiff
        return self.q_cmd, self.stiff_cmd

    def _ramps(self, dt: float) -> None:
        cfg, crawling = self.cfg, self.mode == "crawling"
        self.speed = _ramp(self.speed, self.speed_cmd * self.protect.factor if crawling else 0.0,
                           cfg.commands.speed_rate, dt)
        self.turn = _ramp(self.turn, self.turn_cmd, cfg.commands.turn_rate, dt)
        self.engage = _ramp(self.engage, 1.0 if crawling else 0.0, 1.0, dt)

    def _targets(self, s: Sensor, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint targets and stiffness of the modes without the CPG (before the limits)."""
        cfg, t, m = self.cfg, self._t_mode, self.mode
        ones = np.ones(self.robot.n_joints)
        if m == "idle":
            if np.all(s.stiffness <= LIMP):  # a limp robot may be moved by hand: follow it
                self._from_q, self._from_s = s.q.copy(), s.stiffness.copy()
            return self._from_q, self._from_s
        if m == "posture":
            _, frames = self._plan()  # None: straight to the crawl posture; else getting up
            total = cfg.daemon.posture_s if frames is None else sum(f[1] for f in frames)
            st = self._from_s + (ones - self._from_s) * keyframes.smooth(2 * t / cfg.daemon.posture_s)
            if t >= total and calibrated(self.estimator, t - total):
                self._enter(self._after_posture, "posture reached")
            if frames is None:
                u = keyframes.smooth(t / cfg.daemon.posture_s)
                return self._from_q + u * (self.posture - self._from_q), st
            return keyframes.along(self._from_q, frames, t), st
        if m == "resting":
            _, frames = self._plan()  # lower to the belly (held stiffness), then relax
            lower, relax = sum(f[1] for f in frames), cfg.daemon.rest_relax_s
            st = self._from_s * (1.0 - keyframes.smooth((t - lower) / relax))
            if t >= lower + relax and not self.rested:
                self.rested = True
                log.info("rest complete: stiffness off")
            return (s.q.copy() if self.rested else keyframes.along(self._from_q, frames, t)), st
        # fault
        if self.fault == "fallen":
            relax = 1.0 - keyframes.smooth((t - FALL_HOLD_S) / FALL_RELAX_S)
            return self._from_q, self._from_s * relax
        return self._from_q, self._from_s

    def _cpg_command(self, s: Sensor, dt: float, max_step: np.ndarray, out: np.ndarray) -> None:
        """Crawling / paused: the CPG drives the joints, blended in by `engage`, limited into out,
        in one call of crawld.core.tick.crawl_step: what extended.measured_x, Cpg.advance,
        extended.joint_targets and safety.limit define (tests/test_tick_kernel.py holds it to
        them)."""
        cfg, cpg, speed = self.cfg, self.cpg, self.speed
        if (self.mode == "crawling" and self.grip.update(float(s.imu_angle[1]), self.cycle.new)
                and not self.knee_lift):
            self._set_knee_lift(True)
        al, ar, (k_left, k_right), sweep = self._steer(dt)
        cp, m = self._cp, self._m
        run = speed > 0
        cp[tick.C_STEPS] = cpg.take(dt, speed) if run else 0
        cp[tick.C_OMEGA_STANCE] = speed * cfg.cpg.omega_stance  # eq 6, both ω scaled by speed
        cp[tick.C_OMEGA_SWING] = speed * cfg.cpg.omega_swing
        cp[tick.C_MEASURE] = run and cfg.feedback.measured
        m[:] = (cfg.cpg.omega_swing * max(speed, 1e-3), cfg.cpg.mu, al, ar, k_left, k_right,
                sweep, self.engage)
        kx, ky = cpg.coupling
        cpg.check(tick.crawl_step(cpg.x, cpg.y, cpg.mu, kx, ky, cp, s.q, self.posture,
                                  self._map, self._joints, m, self.q_cmd, max_step,
                                  self.robot.lower, self.robot.upper, out, self._x_meas),
                  speed, self._x_meas)

    def _set_knee_lift(self, on: bool) -> None:
        """Switch the knee lift (crawld.core.grip) in, with the thigh posture it needs, or out."""
        self.knee_lift = on
        if not on:
            self._map, self.posture = self._map_plain, self._posture_plain
            return
        self._map, self.posture = self._map_lift, self._posture_lift
        log.warning("the floor grips the knees (torso pitch range %.3f rad per cycle, %d cycles): "
                    "knee lift in", self.grip.last_range, self.grip.high)

    def _window(self, dt: float) -> float:
        """The heading means' span (crawld.core.heading.window_s) over this tick's gait cycle."""
        cpg = self.cfg.cpg
        period = self.cycle.update(dt, float(self.cpg.y[0]), self.speed, cpg.omega_stance,
                                   cpg.omega_swing)
        return window_s(period, self.cfg.imu)

    def _steer(self, dt: float):
        """(al, ar, stride, sweep) for this tick: the closed yaw-rate loop, or the paper's eq 9
        map."""
        cfg, st = self.cfg, self.steering
        if cfg.turn.control == "open":
            self.reach.update(dt, False, 0.0, 0.0, False)
            return turning.open_loop(self.turn, cfg.extended, cfg.turn)
        # steer once the crawl is up to its commanded speed: while it starts or changes speed it
        # cannot turn as asked, and a reference run ahead meanwhile would be caught up later
        steady = self.engage >= 1.0 and abs(self.speed - self.speed_cmd) < 1e-6
        crawling = self.mode == "crawling" and self.speed > 0
        rate = self.turn * st.max_rate(self.speed) if crawling else 0.0
        if crawling and steady:
            st.u_max = turning.effort_max(cfg.turn, self.speed)  # what it can use at this speed
            est, st.speed = self.estimator, self.speed
            st.update(rate, math.degrees(est.heading_mean), est.window_s, dt)
            self.reach.update(dt, True, rate, math.degrees(est.heading_mean), st.saturated)
        else:  # not steering: keep the effort, start from the heading it has when steady
            st.retarget()
            st.rate_cmd, st.saturated = rate, False
            self.reach.update(dt, False, rate, 0.0, False)
        return turning.allocate(st.u, cfg.extended, cfg.turn, self.speed,
                                st.sweep_max(self.speed))

    def snapshot(self) -> dict:
        """Small JSON-able view for status and state (called off the control thread)."""
        return {
            "mode": self.mode,
            "fault": self.fault,
            "speed": self.speed_cmd,
            "turn": self.turn_cmd,
            "gait": self.gait,
            "speed_effective": round(self.speed, 4),
            "turn_effective": round(self.turn, 4),
            "heading_deg": round(math.degrees(self.estimator.heading), 3),
            "yaw_rate_dps": round(math.degrees(self.estimator.rate_mean), 3),
            "yaw_rate_cmd_dps": (round(self.steering.rate_cmd, 3)
                                 if self.cfg.turn.control == "closed" else None),
            "steering_saturated": bool(self.reach.saturated),
            # what steering_saturated was judged on: the gyro's rate over its window, the
            # fraction of that window the effort was at its bound (None: not judged yet)
            "yaw_rate_window_dps": (None if self.reach.rate_est_dps is None
                                    else round(self.reach.rate_est_dps, 3)),
            "steering_limit_frac": (None if self.reach.limit_frac is None
                                    else round(self.reach.limit_frac, 3)),
            "steering_effort": round(self.steering.u, 3),
            "knee_lift": self.knee_lift,
            "pitch_range_rad": (None if self.grip.last_range is None
                                else round(self.grip.last_range, 4)),
            "odom": None if self.odom is None else self.odom.odom.as_dict(),
            **self.protect.snapshot(),  # protect, temperature_c
        }
