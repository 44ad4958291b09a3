"""The built-in objectives of `crawld tune`: a trial's value from the sim summaries of its runs
(one per seed × floor, × turn for tracking). Higher is better for every one. Pure.

- speed:     mean steady speed over the second half (m/s).
- straight:  steady speed less STRAIGHT_COST m/s for every °/min the heading changed over the
             run, so a gait that drifts 5°/min pays 0.01 m/s (8 % of the default's 0.123).
- stability: minus the mean of the torso's pitch and roll limit-cycle variation
             (crawld.core.stability: 0 for cycles that repeat exactly, ~1 for none).
- tracking:  minus the mean |yaw rate − set-point| (°/s) over the turn grid TURNS.

A run that falls is never averaged in: the trial is pruned (crawld.tools.tune.trial) and keeps
which run fell. Runs are scored alone, then averaged, so the value after k runs (what the
pruner sees) means the same as the final one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

NAMES = ("speed", "straight", "stability", "tracking")
STRAIGHT_COST = 0.002  # m/s per °/min of heading change
TURNS = (-1.0, 0.0, 1.0)  # tracking's turn commands: full right, straight, full left


@dataclass(frozen=True)
class Case:
    """One run of a trial: a seed, a floor (config overrides) and, for tracking, a turn."""

    seed: int
    floor: tuple[str, ...] = ()
    turn: float | None = None

    @property
    def label(self) -> str:
        parts = [f"seed={self.seed}", *self.floor]
        if self.turn is not None:
            parts.append(f"turn={self.turn:g}")
        return " ".join(parts)


def cases(objective: str, seeds: list[int], floors: list[tuple[str, ...]]) -> list[Case]:
    """Every run of one trial, in the order they run (seed innermost: the first floor's seeds
    give the pruner a full picture of that floor first)."""
    turns = TURNS if objective == "tracking" else (None,)
    return [Case(s, f, t) for f in floors for t in turns for s in seeds]


def needs_limit_cycle(objective: str) -> bool:
    return objective == "stability"


def score(objective: str, s: dict) -> float | None:
    """One run's value from its summary (None: the summary cannot say, e.g. fewer than two
    whole gait cycles for a limit cycle). The caller handles falls before scoring."""
    if objective == "speed":
        return float(s["steady_speed_mps"])
    if objective == "straight":
        minutes = s["sim_seconds"] / 60.0
        return float(s["steady_speed_mps"]) - STRAIGHT_COST * abs(s["heading_change_deg"]) / minutes
    if objective == "stability":
        pv, rv = s.get("pitch_variation"), s.get("roll_variation")
        if pv is None or rv is None or not (math.isfinite(pv) and math.isfinite(rv)):
            return None
        return -(pv + rv) / 2.0
    if objective == "tracking":
        if s.get("yaw_rate_cmd_dps") is None:  # open-loop turning has no set-point
            return None
        err = abs(s["yaw_rate_dps"] - s["yaw_rate_cmd_dps"])
        return -float(err) if math.isfinite(err) else None
    raise ValueError(f"objective {objective!r}: allowed: {', '.join(NAMES)}")


def combine(values: list[float]) -> float:
    """A trial's value from its runs' values: the mean (every run counts the same)."""
    return float(sum(values) / len(values))
