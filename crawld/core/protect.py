"""The robot's protection: joint temperatures, the robot's own temperature status and the battery,
judged every sample, so the daemon slows and lies down before the robot's own protection cuts the
joints (NAO: status 1 stiffness reduced, 2 by over 30 %, 3 stiffness 0: a limp fall mid-stride).

States, hottest first: fault (a joint at status 3: at once), rest (a joint at rest_c or status 2,
or the battery below battery_rest: the controlled rest, then a fault), slow (at slow_c or status
1), warn (at warn_c), ok. rest and fault are latched until `clear()` (a `start` the protection
allows); warn and slow are left only hysteresis_c below their threshold, so the robot does not
oscillate between them.

The slow law (docs/reliability.md "Protection"): the commanded speed is multiplied by
factor = 1 − (1 − slow_min) · clip((T − slow_c) / (rest_c − slow_c), 0, 1) for the hottest
joint's T; the CPG's frequencies scale with speed (eq 6), so this is a slower cadence, reached
through the speed ramp (commands.speed_rate): never faster than what was commanded. Status 1
alone gives slow_min.

Nothing from the robot is trusted blindly: a NaN or implausible temperature, a status outside
0..3, a charge outside 0..1 is refused and counted (`refused`), and the joint keeps its last good
value: never taken as cool. A joint never reported is unknown (None), not 0 °C.
"""

from __future__ import annotations

import math

import numpy as np

from crawld.config import ProtectConfig

# crawld.link.protocol's bits and code, repeated: core imports no link (tests/test_layout.py), and
# tests/test_protect_core.py holds the two equal
HAS_TEMPERATURE, HAS_TEMP_STATUS, HAS_BATTERY = 0x01, 0x04, 0x08
STATUS_UNKNOWN = 255  # a joint whose status is not reported (not refused)

PLAUSIBLE_C = (-40.0, 200.0)  # a reading outside is a broken sensor or a bad frame
ACTIVE = ("posture", "crawling", "paused")  # the modes a rest is ordered from
TIMELINE = 64  # state changes kept (sim time, state, reason)
# Judged at 10 Hz of robot time, not every tick: heat builds over seconds (the robot's own status
# too), and the judgement costs several ticks' compute budget (docs/benchmarks.md)
PERIOD_S = 0.1


class Protection:
    def __init__(self, cfg: ProtectConfig, names):
        self.cfg, self.names = cfg, tuple(names)
        n = len(self.names)
        self.temperature = np.full(n, math.nan)  # last good value per joint (NaN: unknown)
        self.peak = np.full(n, math.nan)
        self.status = np.zeros(n, dtype=np.uint8)  # last good robot-reported status
        self.battery: float | None = None
        self.state, self.reason = "ok", None
        self.latched = ""  # "rest" | "fault": held until clear()
        self.factor = 1.0  # the speed multiplier of the slow law
        self.refused = 0
        self.hottest: tuple[str, float] | None = None
        self.timeline: list[tuple[float, str, str | None]] = []
        self._last = -math.inf  # robot time of the last judgement

    # --- the sample -----------------------------------------------------------------------
    def _take(self, temperature, status, battery, has: int) -> None:
        """Keep the good values of one sample; count and drop the bad ones."""
        if has & HAS_TEMPERATURE and temperature is not None:
            t = np.asarray(temperature, dtype=float)
            good = (t >= PLAUSIBLE_C[0]) & (t <= PLAUSIBLE_C[1])  # False for NaN too
            bad = int(len(t) - np.count_nonzero(good))
            if bad:
                self.refused += bad
                self.temperature[good] = t[good]
            else:
                self.temperature[:] = t
            np.fmax(self.peak, self.temperature, out=self.peak)
        if has & HAS_TEMP_STATUS and status is not None:
            st = np.asarray(status)
            good = st <= 3
            if not good.all():  # a status not reported is unknown, not refused
                self.refused += int(np.count_nonzero(~good & (st != STATUS_UNKNOWN)))
                self.status[good] = st[good]
            else:
                self.status[:] = st
        if has & HAS_BATTERY:
            if math.isfinite(battery) and 0.0 <= battery <= 1.0:
                self.battery = float(battery)
            else:
                self.refused += 1

    def update(self, s, mode: str, rested: bool) -> str:
        """Judge one sample s (crawld.link.protocol.Sensor); the controller's order: "fault"
        (now), "rest" (the controlled rest from an active mode; "fault" once lying rested), or ""."""
        if s.has & (HAS_TEMPERATURE | HAS_TEMP_STATUS | HAS_BATTERY) and not (
                self._last <= s.sim_time < self._last + PERIOD_S - 1e-6):  # time back: a new robot
            self._last = s.sim_time
            self._take(s.temperature, s.temp_status, s.battery, s.has)
            was = self.state
            self._judge()
            if self.state != was and len(self.timeline) < TIMELINE:  # the state changes, for the sim summary
                self.timeline.append((round(s.sim_time, 2), self.state, self.reason))
        if self.latched == "fault" and mode != "fault":
            return "fault"
        if self.latched == "rest" and mode in ACTIVE:
            return "rest"
        if self.latched == "rest" and mode == "resting" and rested:  # lying, relaxed: the fault
            if self.state != "fault" and len(self.timeline) < TIMELINE:
                self.timeline.append((round(s.sim_time, 2), "fault", self.reason))
            self.state = "fault"
            return "fault"
        return ""

    def _judge(self) -> None:
        c, t = self.cfg, self.temperature
        known = not np.isnan(t).all()
        i = int(np.nanargmax(t)) if known else -1
        tmax = float(t[i]) if known else -math.inf
        self.hottest = (self.names[i], round(tmax, 1)) if known else None
        smax = int(self.status.max())
        hot = self.names[int(np.argmax(self.status))]
        if smax >= 3:
            self._latch("fault", f"{hot} critically hot (robot status 3)")
        elif smax >= 2:
            self._latch("rest", f"{hot} very hot (robot status 2)")
        elif tmax >= c.rest_c:
            self._latch("rest", f"overheated: {self.names[i]} {tmax:.1f} °C")
        elif self.battery is not None and self.battery < c.battery_rest:
            self._latch("rest", "battery low")
        if self.latched:
            self.factor = 0.0
            self.state = "fault" if self.latched == "fault" else self.state
            return
        was, h = self.state, c.hysteresis_c
        if smax >= 1 or tmax >= c.slow_c or (was == "slow" and tmax >= c.slow_c - h):
            self.state = "slow"
            u = min(1.0, max(0.0, (tmax - c.slow_c) / (c.rest_c - c.slow_c)))
            self.factor = c.slow_min if smax >= 1 else 1.0 - (1.0 - c.slow_min) * u
            self.reason = (f"{hot} hot (robot status 1)" if smax >= 1
                           else f"{self.names[i]} {tmax:.1f} °C")
        elif tmax >= c.warn_c or (was in ("warn", "slow") and tmax >= c.warn_c - h):
            self.state, self.factor, self.reason = "warn", 1.0, f"{self.names[i]} {tmax:.1f} °C"
        else:
            self.state, self.factor, self.reason = "ok", 1.0, None

    def _latch(self, level: str, reason: str) -> None:
        if self.latched == "fault" or (self.latched == level):
            return  # the first reason stands; a fault is not downgraded
        self.latched, self.reason = level, reason
        if self.state != "fault":
            self.state = level

    # --- start ------------------------------------------------------------------------------
    def refuse_start(self) -> str:
        """'' when a start may go ahead (the latch is cleared then), else why not, naming the
        hottest joint or the battery. After a protection rest or fault every joint must be below
        resume_c; a robot not taken down by it may start below rest_c (slow and warn apply)."""
        c, t = self.cfg, self.temperature
        smax = int(self.status.max())
        if smax >= 2:
            return f"{self.names[int(np.argmax(self.status))]} reports temperature status {smax}"
        if not np.isnan(t).all():
            i = int(np.nanargmax(t))
            if t[i] >= (c.resume_c if self.latched else c.rest_c):
                return (f"{self.names[i]} at {t[i]:.1f} °C: wait until every joint is below "
                        f"protect.resume_c {c.resume_c:g} °C")
        if self.battery is not None and self.battery < c.battery_rest:
            return f"battery low: charge {self.battery:.3f} < protect.battery_rest {c.battery_rest:g}"
        self.latched, self.factor = "", 1.0
        self._judge()
        return ""

    def snapshot(self) -> dict:
        """`protect` and `temperature_c` of status and state (JSON-able)."""
        peak = {n: round(float(v), 1) for n, v in zip(self.names, self.peak) if not math.isnan(v)}
        h = self.hottest
        return {"protect": {"state": self.state, "reason": self.reason,
                            "peak_temperature_c": peak,
                            "battery": None if self.battery is None else round(self.battery, 4),
                            "speed_factor": round(self.factor, 3), "refused": self.refused},
                "temperature_c": {"max": None if h is None else h[1],
                                  "joint": None if h is None else h[0]}}
