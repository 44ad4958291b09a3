"""The daemon's brain, without I/O: state machine + CPG + extended map + safety limits.

One `update(sensor, dt)` per control tick returns joint targets and stiffness (the
ros2_control read → update → write middle). Commands come in through `command()`, which
validates against the current state and either applies or raises CommandError (state
unchanged). Time is the tick's dt (wall-clock period, or sim period in lockstep).

Modes: idle → posture → crawling ⇄ paused → resting; fault (bridge lost, fallen) from anywhere.
"""

from __future__ import annotations

import logging

import numpy as np

from crawld import extended, gaits, posture, robot, safety, turning
from crawld.commands import CommandError
from crawld.config import Config
from crawld.cpg import Cpg
from crawld.protocol import Sensor

log = logging.getLogger("crawld.controller")

MODES = ("idle", "posture", "crawling", "paused", "resting", "fault")
FALL_HOLD_S = 0.5  # after a fall: hold the joints this long, then relax
FALL_RELAX_S = 1.0
UPRIGHT_MARGIN = 0.5
LIMP = 0.05  # stiffness at or below which a joint is treated as limp  # upright again only within half the fall limits (hysteresis)


def _smooth(u: float) -> float:
    u = min(1.0, max(0.0, u))
    return u * u * (3 - 2 * u)


def _ramp(value: float, target: float, rate: float, dt: float) -> float:
    step = rate * dt
    return min(target, value + step) if target > value else max(target, value - step)


class Controller:
    def __init__(self, cfg: Config, rng: np.random.Generator | None = None):
        self.cfg = cfg
        self.posture = posture.crawl()
        self.cpg = Cpg(cfg.cpg, cfg.feedback, rng=rng or np.random.default_rng(cfg.sim.seed))
        self.mode, self.fault = "idle", ""
        self.speed_cmd, self.turn_cmd, self.gait = 1.0, 0.0, cfg.cpg.gait
        self.speed, self.turn, self.engage = 0.0, 0.0, 0.0  # ramped values in effect
        self._k_from = self._k_to = gaits.coupling(self.gait, cfg.cpg.k)
        self._blend = 1.0
        self.cpg.set_coupling(*self._k_to)
        self.q_cmd: np.ndarray | None = None
        self.stiff_cmd = np.zeros(robot.N_JOINTS)
        self._t_mode = 0.0  # seconds in the current mode
        self._from_q = self._from_s = None
        self._after_posture = "crawling"
        self.rested = False
        self.transitions: list[tuple[str, str, str]] = []  # (from, to, why) not yet published
        self.last_sensor: Sensor | None = None

    # --- state ---------------------------------------------------------------------------
    def _enter(self, mode: str, why: str) -> None:
        if mode != self.mode:
            log.info("mode %s → %s (%s)", self.mode, mode, why)
            self.transitions.append((self.mode, mode, why))
        self.mode, self._t_mode = mode, 0.0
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
        why = safety.fallen(s.imu_angle, self.cfg.safety, UPRIGHT_MARGIN)
        return f"robot not back in posture: {why}" if why else ""

    # --- commands ------------------------------------------------------------------------
    def command(self, field: str, value) -> dict:
        """Apply a validated command value, or raise CommandError (nothing changes)."""
        if field == "speed":
            self.speed_cmd = value
        elif field == "turn":
            self.turn_cmd = value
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

    def _mode_command(self, verb: str) -> None:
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
        if self.mode in ("crawling", "paused"):
            self._enter(target, f"{verb} command")
        elif self.mode == "posture":
            self._after_posture = target
        else:
            self._after_posture = target
            self._enter("posture", f"{verb} command")

    # --- the tick ------------------------------------------------------------------------
    def _current_coupling(self):
        b = _smooth(self._blend)
        return tuple((1 - b) * f + b * t for f, t in zip(self._k_from, self._k_to))

    def sensor_lost(self) -> None:
        if self.mode != "fault" or self.fault != "bridge lost":
            self.set_fault("bridge lost")
        self.last_sensor = None

    def update(self, s: Sensor, dt: float) -> tuple[np.ndarray, np.ndarray]:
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
        if self._blend < 1.0:
            self._blend = min(1.0, self._blend + dt / cfg.commands.gait_blend_s)
            self.cpg.set_coupling(*self._current_coupling())

        if self.mode in ("posture", "crawling", "paused"):
            why = safety.fallen(s.imu_angle, cfg.safety)
            if not why and self.mode != "posture" and cfg.safety.contact_fall and (
                    s.contact("Torso") or s.contact("Head")):
                why = "torso or head touches the ground"
            if why:
                self.set_fault("fallen")
                log.warning("fall: %s", why)

        q, stiff = self._targets(s, dt)
        q = safety.limit(q, self.q_cmd, safety.slew_step(dt, cfg.safety.slew_scale))
        self.q_cmd, self.stiff_cmd = q, np.clip(stiff, 0.0, 1.0)
        return self.q_cmd, self.stiff_cmd

    def _targets(self, s: Sensor, dt: float) -> tuple[np.ndarray, np.ndarray]:
        cfg, t, m = self.cfg, self._t_mode, self.mode
        ones = np.ones(robot.N_JOINTS)
        crawling = m == "crawling"
        self.speed = _ramp(self.speed, self.speed_cmd if crawling else 0.0,
                           cfg.commands.speed_rate, dt)
        self.turn = _ramp(self.turn, self.turn_cmd, cfg.commands.turn_rate, dt)
        self.engage = _ramp(self.engage, 1.0 if crawling else 0.0, 1.0, dt)

        if m == "idle":
            if np.all(s.stiffness <= LIMP):  # a limp robot may be moved by hand: follow it
                self._from_q, self._from_s = s.q.copy(), s.stiffness.copy()
            return self._from_q, self._from_s
        if m == "posture":
            u = _smooth(t / cfg.daemon.posture_s)
            st = self._from_s + (ones - self._from_s) * _smooth(2 * t / cfg.daemon.posture_s)
            if t >= cfg.daemon.posture_s:
                self._enter(self._after_posture, "posture reached")
            return self._from_q + u * (self.posture - self._from_q), st
        if m == "resting":
            half = cfg.daemon.rest_s / 2
            u = _smooth(t / half)
            q = self._from_q + u * (self.posture - self._from_q)
            st = self._from_s * (1.0 - _smooth((t - half) / half))
            if t >= cfg.daemon.rest_s and not self.rested:
                self.rested = True
                log.info("rest complete: stiffness off")
            return (s.q.copy() if self.rested else q), st
        if m == "fault":
            if self.fault == "fallen":
                relax = 1.0 - _smooth((t - FALL_HOLD_S) / FALL_RELAX_S)
                return self._from_q, self._from_s * relax
            return self._from_q, self._from_s
        # crawling / paused: the CPG drives the joints, blended in by `engage`
        return self._cpg_targets(s, dt), ones

    def _cpg_targets(self, s: Sensor, dt: float) -> np.ndarray:
        cfg = self.cfg
        al, ar = turning.hip_roll_amplitudes(self.turn, cfg.extended, cfg.turn)
        stride = turning.stride_factors(self.turn, cfg.turn)
        x_meas = (extended.measured_x(s.q, self.posture, cfg.extended, stride)
                  if cfg.feedback.measured else None)
        if self.speed > 0:
            self.cpg.advance(dt, self.speed, x_meas)
        q = extended.joint_targets(self.cpg.x, self.cpg.y, self.posture, cfg.extended,
                                   cfg.cpg.omega_swing * max(self.speed, 1e-3), cfg.cpg.mu,
                                   al, ar, stride)
        return self.posture + self.engage * (q - self.posture)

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
        }
