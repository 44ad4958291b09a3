"""The closed steering loop (beyond the paper, which turns open loop by eq 9). Pure.

turn ∈ [−1, 1] → yaw-rate set-point r = turn × max_rate_dps(speed). The set-point is integrated
into a reference heading, and a PI law on the heading error (plus a feed-forward of r) gives
the turn effort u that crawld.core.turning.allocate turns into Al/Ar and stride asymmetry. At turn 0
the reference stands still: the loop holds the heading the robot had when the command (or
`start`) was given, so the yaw of the crawl's start-up is steered out too.
Headings are the estimator's means over one gait cycle, so the crawl's own yaw oscillation is
not corrected; the reference is compared lagged by half that window, as the mean is.
"""

from __future__ import annotations

import bisect

from crawld.config import TurnConfig
from crawld.core.turning import effort_max


class Curve:
    """A by-speed config value (one number, or [[speed, value], ...] interpolated, the ends
    held) looked up in plain floats: np.interp costs ~4 µs, and it is asked every tick."""

    def __init__(self, pts):
        pts = pts if isinstance(pts, list) else [(0.0, float(pts))]
        self.s, self.v = [float(a) for a, _ in pts], [float(b) for _, b in pts]

    def __call__(self, speed: float) -> float:
        s, v = self.s, self.v
        i = bisect.bisect_right(s, speed)
        if i == 0 or i == len(s):
            return v[0] if i == 0 else v[-1]
        u = (speed - s[i - 1]) / (s[i] - s[i - 1])
        return v[i - 1] + u * (v[i] - v[i - 1])


def max_rate_dps(cfg: TurnConfig, speed: float) -> float:
    """°/s at |turn| = 1 at this speed multiplier (the documented curve, interpolated)."""
    return Curve(cfg.max_rate_dps)(speed)


class Steering:
    def __init__(self, cfg: TurnConfig):
        self.cfg = cfg
        self.max_rate = Curve(cfg.max_rate_dps)  # max_rate_dps(cfg, speed), per tick
        self._gain = Curve(cfg.gain_by_speed)
        self.sweep_max = Curve(cfg.sweep_max)  # rad of arm sweep at |u| = 1, by speed
        self.speed = 1.0  # the speed multiplier the loop steers at (its gains follow it)
        self.u_max = effort_max(cfg)
        self.ref = 0.0  # reference heading, ° (the estimator's frame)
        self.integral = 0.0  # ° s
        self.u = 0.0
        self.rate_cmd = 0.0  # °/s
        self.saturated = False
        self.error = 0.0  # °
        self._retarget = True
        self.hold: float | None = None  # ° held at turn 0 (the heading at the command)

    def command(self, hold_deg: float | None) -> None:
        """A new turn command: hold_deg (the heading then) for turn 0, None to track a rate."""
        self.hold = hold_deg
        self._retarget = True

    def retarget(self) -> None:
        """Steering (re)starts: a tracked rate is integrated from the robot's heading then."""
        self._retarget = True

    def update(self, rate_cmd_dps: float, heading_mean_deg: float, window_s: float,
               dt: float) -> float:
        cfg = self.cfg
        lag = rate_cmd_dps * window_s / 2  # the cycle mean trails the heading by half a window
        if self._retarget:
            self.ref = heading_mean_deg + lag if self.hold is None else self.hold
            self.integral, self._retarget = 0.0, False
        self.rate_cmd = rate_cmd_dps
        if self.hold is None:
            self.ref += rate_cmd_dps * dt
            # the reference never runs more than lead_deg ahead of the robot (no wind-up)
            self.ref = min(max(self.ref, heading_mean_deg + lag - cfg.lead_deg),
                           heading_mean_deg + lag + cfg.lead_deg)
        e = self.ref - lag - heading_mean_deg
        g = self._gain(self.speed)  # gain schedule: the lurching top speeds get a gentler loop
        u = cfg.kff * rate_cmd_dps + g * (cfg.kp * e + cfg.ki * self.integral)
        sat = abs(u) >= self.u_max
        if not (sat and e * u > 0):  # integrate unless that drives further into saturation
            self.integral += e * dt
            if cfg.ki > 0:
                cap = 2 * self.u_max / (g * cfg.ki) if g > 0 else 0.0
                self.integral = min(max(self.integral, -cap), cap)
        self.error, self.saturated = e, sat
        self.u = max(-self.u_max, min(self.u_max, u))
        return self.u
