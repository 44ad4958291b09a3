"""One trial of `crawld tune`: the sampled config run over every case (seed × floor [× turn]),
each run's summary kept on the trial, its checkpoints reported as intermediate values, a fall
pruned.

Runs go through crawld.tools.evaluate: the `crawld sim` control path in one process (the same
protocol codec each tick, the same summary for the same seed; tests/test_gait_tools.py holds
that), at the engine's speed, and with the per-tick pitch and roll the stability objective's
limit cycle needs (the sim summary does not carry them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import optuna

from crawld import config as cfgmod
from crawld.tools.tune import objectives, space

CHECKPOINTS = 4  # intermediate values per run: at 1/4, 2/4, 3/4 and the whole of --seconds
# the summary fields a trial keeps per run (user attribute "runs"), beside the case and value
KEPT = ("sim_seconds", "distance_m", "lateral_m", "steady_speed_mps", "heading_change_deg",
        "yaw_rate_dps", "yaw_rate_cmd_dps", "max_roll_deg", "fell", "phase_lags_deg",
        "pitch_variation", "roll_variation")


@dataclass
class Spec:
    """What every worker needs to run trials (picklable: workers are spawned)."""

    objective: str
    params: list[space.Param]
    seeds: list[int]
    floors: list[tuple[str, ...]]
    seconds: float
    engine: str
    base: dict = field(default_factory=dict)
    tuner: str = ""

    def cases(self) -> list[objectives.Case]:
        return objectives.cases(self.objective, self.seeds, self.floors)

    def key(self) -> dict:
        """What makes two trials' values comparable; a study remembers it and refuses another."""
        return {"objective": self.objective, "seconds": self.seconds, "seeds": self.seeds,
                "floors": [list(f) for f in self.floors], "engine": self.engine,
                "params": {p.key: [p.lo, p.hi] for p in self.params}, "base": self.base}


def _limit_cycle(run, upto: int) -> dict:
    """Pitch/roll variation of the first `upto` ticks, unrounded (the sim JSON's, to 4 places)."""
    from crawld.telemetry import summary

    return summary.limit_cycle_variation(run.t[:upto], run.imu[:upto, 1], run.imu[:upto, 0],
                                         run.y[:upto, 0])


def run_case(spec: Spec, values: dict, case: objectives.Case) -> tuple[dict, list[dict]]:
    """(summary of the whole run, summaries of its first 1/4, 2/4, 3/4) for one case: each what
    `crawld sim --seconds S --seed N [--turn T]` with that config would print."""
    from crawld.telemetry import summary
    from crawld.tools import evaluate

    cfg = space.build(spec.base, values, case.floor)
    run = evaluate.run(cfg, spec.seconds, seed=case.seed, turn=case.turn, engine=spec.engine)
    final = dict(run.summary)
    want_lc = objectives.needs_limit_cycle(spec.objective)
    if want_lc:
        final.update(_limit_cycle(run, len(run.t)))
    period = 1.0 / cfg.loop.rate_hz
    cuts = []
    for k in range(1, CHECKPOINTS):
        i = int(round(len(run.t) * k / CHECKPOINTS))
        if i < 2:
            continue
        s = {"sim_seconds": round(float(run.t[i - 1] - run.t[0]) + period, 4)}
        s.update(summary.summarize(run.t[:i], run.pose[:i], run.imu[:i, 0], run.y[:i]))
        s["yaw_rate_cmd_dps"] = final["yaw_rate_cmd_dps"]
        if want_lc:
            s.update(_limit_cycle(run, i))
        cuts.append(s)
    return final, cuts


def _kept(case: objectives.Case, s: dict, value) -> dict:
    out = {"case": case.label, "seed": case.seed, "value": value}
    out.update({k: s[k] for k in KEPT if k in s})
    return out


class Objective:
    """The function Optuna calls per trial: higher is better."""

    def __init__(self, spec: Spec):
        self.spec = spec
        self.cases = spec.cases()

    def suggest(self, trial: optuna.Trial) -> dict:
        return {p.key: (trial.suggest_int(p.key, int(p.lo), int(p.hi)) if p.integer
                        else trial.suggest_float(p.key, p.lo, p.hi)) for p in self.spec.params}

    def __call__(self, trial: optuna.Trial) -> float:
        spec = self.spec
        values = self.suggest(trial)
        try:
            space.build(spec.base, values)
        except cfgmod.ConfigError as e:  # within every range, refused by a cross-field rule
            trial.set_user_attr("invalid", str(e))
            raise optuna.TrialPruned(f"config refused: {e}") from None
        runs, scored = [], []
        for j, case in enumerate(self.cases):
            final, cuts = run_case(spec, values, case)
            for k, s in enumerate([*cuts, final]):
                v = objectives.score(spec.objective, s)
                if v is not None and math.isfinite(v):
                    trial.report(objectives.combine([*scored, v]), step=j * CHECKPOINTS + k)
            v = None if final["fell"] else objectives.score(spec.objective, final)
            runs.append(_kept(case, final, v))
            trial.set_user_attr("runs", runs)
            if final["fell"]:  # never averaged in: the trial ends here, saying which run fell
                trial.set_user_attr("fell", case.label)
                raise optuna.TrialPruned(f"fell: {case.label}")
            if v is None or not math.isfinite(v):
                trial.set_user_attr("unscored", case.label)
                raise optuna.TrialPruned(f"no {spec.objective} value: {case.label}")
            scored.append(v)
            # between runs, against the other trials after as many runs: skip the rest if worse
            if j < len(self.cases) - 1 and trial.should_prune():
                raise optuna.TrialPruned(f"below the median after {case.label}")
        return objectives.combine(scored)

