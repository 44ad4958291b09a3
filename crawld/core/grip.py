"""Knee lift on demand: a floor that grips the swinging knee, sensed by the IMU alone (beyond the
paper). Pure.

On a grippy floor the knee dragged forward in swing sticks, the leg pushes the body back instead,
and the torso pitches hard within every gait cycle: its pitch range per cycle (AngleY, peak to
peak) is 0.12–0.27 rad at friction 1.5–2.0 from the first cycles, 0.066–0.099 on the default,
slippery and soft floors (docs/gait.md, "Floors"). `grip.cycles` cycles in a row above
`grip.pitch_range_rad` switch in the knee lift (eq 8's Gaussian on the leg cell, with the thigh
posture it needs); it stays in for the rest of that crawl, as the floor does.
"""

from __future__ import annotations

from crawld.config import GripConfig


class GripMonitor:
    def __init__(self, cfg: GripConfig):
        self.cfg = cfg
        self.reset()

    def reset(self) -> None:
        self.lo, self.hi = float("inf"), float("-inf")  # torso pitch within this cycle, rad
        self.high = 0  # cycles in a row above the threshold
        self.last_range: float | None = None  # rad, of the last whole cycle
        self.gripped = False
        self._started = False  # the first onset only opens a cycle (it may be partial)

    def update(self, pitch: float, cycle_onset: bool) -> bool:
        """One sample of IMU pitch; cycle_onset at each gait cycle's start. True once gripped."""
        if cycle_onset:
            if self._started:
                self.last_range = self.hi - self.lo
                self.high = self.high + 1 if self.last_range > self.cfg.pitch_range_rad else 0
                if self.cfg.auto and self.high >= self.cfg.cycles:
                    self.gripped = True
            self._started = True
            self.lo, self.hi = pitch, pitch
        else:
            self.lo, self.hi = min(self.lo, pitch), max(self.hi, pitch)
        return self.gripped
