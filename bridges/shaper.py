"""What reaches a real robot from the latest daemon command (the NAOqi and LoLA bridges): the
watchdog's hold and relax, stiffness ramped up before the first motion, which starts from the
measured angles. Pure: time is passed in."""

from __future__ import annotations

import numpy as np

from bridges.common import Watchdog
from crawld.link import protocol

LIMP = 0.01  # below this stiffness everywhere the robot is not held: no position commands


def _smooth(u: float) -> float:
    u = min(1.0, max(0.0, u))
    return u * u * (3 - 2 * u)


class Shaper:
    """What reaches the robot, given the latest command (pure: time passed in, seconds).

    Phases: idle (never engaged) · ramp (stiffness rising toward the command, no positions) ·
    interp (first motion: measured angles → command over interp_s) · track (commands as they
    come) · hold / relax / relaxed (watchdog: measured positions sent once, or with
    hold_measured=False nothing new, the last target stays; then stiffness ramped to 0).
    Stiffness never rises faster than 1 per ramp_s; it may fall at once.
    step() returns (positions or None, stiffness or None): None = send nothing.
    """

    @classmethod
    def from_config(cls, bridge_cfg, ramp_s: float, interp_s: float,
                    hold_measured: bool = True) -> "Shaper":
        """With the watchdog of config.BridgeConfig (watchdog_ms, relax_after_s, relax_ramp_s)."""
        b = bridge_cfg
        return cls(Watchdog(b.watchdog_ms / 1000.0, b.relax_after_s, b.relax_ramp_s), ramp_s,
                   interp_s, hold_measured)

    def __init__(self, watchdog: Watchdog, ramp_s: float, interp_s: float,
                 hold_measured: bool = True):
        self.watchdog, self.ramp_s, self.interp_s = watchdog, ramp_s, interp_s
        self.hold_measured = hold_measured
        self.phase = "idle"
        self.cmd: protocol.Command | None = None
        self.s_out: np.ndarray | None = None  # stiffness the robot was last told (None: ask it)
        self._last_t = 0.0
        self._hold_s = None
        self._t0, self._q0 = 0.0, None

    def status(self, now: float, bridge_cfg) -> dict:
        """The phase and the watchdog, for a robot bridge's status (config.BridgeConfig)."""
        wd = self.watchdog
        return {"phase": self.phase, "watchdog": wd.state(now),
                "watchdog_ms": bridge_cfg.watchdog_ms, "relax_after_s": bridge_cfg.relax_after_s,
                "stiffness_scale": wd.stiffness_scale(now)}

    @property
    def engaged(self) -> bool:
        return self.phase != "idle"

    @property
    def moving(self) -> bool:
        return self.phase in ("interp", "track")

    def reset(self) -> None:
        """New NAOqi connection: the robot's state is unknown until measured again."""
        if self.engaged:
            self.phase = "hold"  # it may still be stiff from us: the watchdog still applies
        self.s_out, self._hold_s = None, None

    def daemon_lost(self, now: float, latest) -> None:
        """The daemon is gone: hold from now (not after the watchdog), and take `latest`, the
        newest command received, as seen, so that one arriving late is never applied."""
        self.cmd = latest if latest is not None else self.cmd
        self.watchdog.expire(now)

    def step(self, now: float, cmd, q_meas: np.ndarray, s_meas: np.ndarray):
        new = cmd is not None and cmd is not self.cmd
        if new:
            self.cmd = cmd
            self.watchdog.command_received(now)
        if self.s_out is None:
            self.s_out, self._last_t = s_meas.copy(), now
        dt = min(max(now - self._last_t, 0.0), 0.1)
        self._last_t = now
        wd = self.watchdog.state(now)
        if wd == "waiting" or (wd != "ok" and not self.engaged):
            return None, None
        if wd != "ok":
            return self._silent(now, wd, q_meas)
        return self._active(now, dt, new, q_meas)

    def _send_stiffness(self, s: np.ndarray):
        if np.array_equal(s, self.s_out):
            return None
        self.s_out = s.copy()
        return s

    def _silent(self, now: float, wd: str, q_meas: np.ndarray):
        # hold where the joints are (sent once), or leave the last target where it is
        q = q_meas.copy() if self.moving and self.hold_measured else None
        if self.phase in ("ramp", "interp", "track") or self._hold_s is None:
            self._hold_s = self.s_out.copy()
        self.phase = wd
        return q, self._send_stiffness(self._hold_s * self.watchdog.stiffness_scale(now))

    def _active(self, now: float, dt: float, new: bool, q_meas: np.ndarray):
        c = self.cmd
        if self.phase in ("idle", "hold", "relax", "relaxed"):
            self.phase, self._hold_s = "ramp", None
        s = np.minimum(c.stiffness, self.s_out + dt / self.ramp_s)
        limp = s.max() < LIMP
        if limp and self.moving:
            self.phase = "ramp"
        if self.phase == "ramp" and not limp and np.all(s >= c.stiffness):
            self.phase, self._t0, self._q0 = "interp", now, q_meas.copy()
        q = None
        if self.phase == "interp":
            u = _smooth((now - self._t0) / self.interp_s)
            q = self._q0 + u * (c.q - self._q0)
            if u >= 1.0:
                self.phase = "track"
        elif self.phase == "track" and new:
            q = c.q.copy()
        return q, self._send_stiffness(s)
