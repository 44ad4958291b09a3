"""`crawld compare --models nao,icub`: the paper's NAO-versus-iCub comparison from real runs.

For each model, under the same core CPG and config (plus the robot's own `robot.model`):
- the main run, `crawld sim --link inproc`'s (crawld.tools.evaluate.run: run_sim with every
  tick recorded): its summary is the JSON's, its record makes the figures;
- side runs the same way (the code docs/gait.md's tables come from): speed 0.5 / 1 / 1.5, and
  speed 1 without eq 7's stop
  transition (`feedback.stop=false`), each min(S, 20) s, with the same seed.
Writes DIR/summary.md (Table I, gait figures, speed against command, stop transition),
fig5_snapshots.png, fig7_cpg.png, fig9_pitch_roll.png. One physics process at a time.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from crawld import config as cfgmod
from crawld import robots
from crawld.core import gaits, phase, stopping
from crawld.core.gaits import LIMBS
from crawld.tools import dof
from crawld.tools.evaluate import MIN_SCORED_S, Run

SECONDS = (MIN_SCORED_S, 3600.0)  # a shorter run holds no steady cycle to compare
SIDE_SECONDS = 20.0  # each side run: min(S, this)
SPEEDS = (0.5, 1.0, 1.5)
STOP_OFF = "feedback.stop=false"


def parse_models(text: str) -> list[str]:
    """Distinct robot folder names, comma-separated; ValueError naming the allowed ones."""
    allowed = robots.available()
    names = [m.strip() for m in text.split(",") if m.strip()]
    if not names:
        raise ValueError(f"--models {text!r}: name at least one of {', '.join(allowed)}")
    for m in names:
        if m not in allowed:
            raise ValueError(f"--models: unknown model {m!r}: allowed: {', '.join(allowed)}")
    if len(set(names)) != len(names):
        raise ValueError(f"--models {text!r}: each model once")
    return names


def model_config(args, model: str) -> tuple[cfgmod.Config, list[str]]:
    sets = [*args.set, f"robot.model={model}"]
    return cfgmod.load(args.config, sets), sets


def main_run(args, model: str, seconds: float, side_s: float) -> tuple[Run, Run]:
    """`crawld sim --seconds S --seed N --engine E` for one model, recorded per tick (on the
    in-process link: the same summary as over zenoh), and its first side_s: the side run at
    speed 1 (the default speed; lockstep runs are deterministic, so that is the same run)."""
    from crawld.tools import evaluate

    cfg, _ = model_config(args, model)
    if side_s >= seconds:
        run = evaluate.run(cfg, seconds, args.seed, engine=args.engine)
        return run, run
    run = evaluate.run(cfg, seconds, args.seed, engine=args.engine, checkpoints=side_s)
    head = run.head(side_s)
    del run.summary["checkpoints"]  # the summary stays `crawld sim`'s
    return run, head


def side_runs(args, model: str, seconds: float, at_speed_1: Run) -> dict:
    """{"speeds": {speed: Run}, "stop_off": Run}: at_speed_1 and an evaluate.run of its own
    world for each other speed and for the stop transition off."""
    from crawld.tools import evaluate

    cfg, sets = model_config(args, model)
    off = cfgmod.load(args.config, [*sets, STOP_OFF])
    seed = cfg.sim.seed if args.seed is None else args.seed
    speeds = {v: at_speed_1 if v == 1.0 else evaluate.run(cfg, seconds, seed, speed=v,
                                                          engine=args.engine) for v in SPEEDS}
    return {"speeds": speeds,
            "stop_off": evaluate.run(off, seconds, seed, speed=1.0, engine=args.engine)}


def main_joints(model: str) -> np.ndarray:
    """Body indices of the four cells' main joints, in LIMBS order."""
    r = robots.get(model)
    return np.array([r.index[r.main_joint[limb]] for limb in LIMBS])


def gait_figures(run: Run, model: str, gait: str) -> dict:
    """Period, duty factor, lags, limit cycle and stop transition of one run (second half;
    limit cycle after min(10 s, a third)); NaN / None where the run holds too few cycles."""
    t, y = run.t, run.y
    half = float(t[t.size // 2])
    periods = [phase.period(t, y[:, i], half) for i in range(len(LIMBS))]
    duties = [phase.duty_factor(t, y[:, i], half) for i in range(len(LIMBS))]
    lags = phase.phase_lags(t, y, half)
    out = {
        "period_s": _nanmedian(periods), "duty_factor": _nanmean(duties),
        "phase_lags_deg": lags, "lag_error_deg": phase.lag_error(lags, gaits.expected_lags(gait)),
        "stop": stopping.held_motion(t, run.q[:, main_joints(model)], y, half),
        # the same of the commanded angles: what eq 7 asks, against what the joint does
        "stop_commanded_ratio": stopping.held_motion(t, run.q_cmd[:, main_joints(model)], y,
                                                     half)["ratio"],
    }
    for k in ("pitch_variation", "roll_variation"):  # None under 2 whole cycles
        out[k] = math.nan if run.summary[k] is None else run.summary[k]
    return out


def _nanmedian(v) -> float:
    v = [x for x in v if math.isfinite(x)]
    return float(np.median(v)) if v else math.nan


def _nanmean(v) -> float:
    v = [x for x in v if math.isfinite(x)]
    return float(np.mean(v)) if v else math.nan


def json_safe(v):
    """NaN as null and numpy scalars as floats, so the line stays valid JSON."""
    if isinstance(v, dict):
        return {str(k): json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return None if not math.isfinite(v) else float(v)
    if isinstance(v, np.integer):
        return int(v)
    return v


def _fail(msg: str) -> int:
    print(f"crawld compare: {msg}", file=sys.stderr)
    return 1


def check(args) -> tuple[list[str], float]:
    models = parse_models(args.models)
    s = args.seconds
    if not SECONDS[0] <= s <= SECONDS[1]:  # NaN fails too
        raise ValueError(f"--seconds {s}: allowed: {SECONDS[0]:g} to {SECONDS[1]:g}")
    if args.engine not in ("pybullet", "mujoco"):
        raise ValueError(f"--engine {args.engine!r}: allowed: pybullet, mujoco")
    return models, s


def main(args, cfg) -> int:
    import logging

    from crawld.tools import compare_figs, compare_md

    logging.basicConfig(level=logging.WARNING, format="%(name)s %(levelname)s %(message)s")
    try:
        models, seconds = check(args)
        for m in models:  # a bad --set or config fails here, before any run
            model_config(args, m)
    except cfgmod.ConfigError as e:
        return _fail("; ".join(e.problems))
    except ValueError as e:
        return _fail(str(e))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        return _fail(f"--out {out}: {e.strerror}")
    side_s = min(seconds, SIDE_SECONDS)
    runs, sides, figs, tables = {}, {}, {}, {}
    try:
        for m in models:
            print(f"{m}: {seconds:g} s crawl ({args.engine}) ...", flush=True)
            runs[m], at_speed_1 = main_run(args, m, seconds, side_s)
            print(f"{m}: side runs, speed {'/'.join(f'{v:g}' for v in SPEEDS)} and stop "
                  f"transition off, {side_s:g} s each ...", flush=True)
            sides[m] = side_runs(args, m, side_s, at_speed_1)
            gait = model_config(args, m)[0].cpg.gait
            figs[m] = gait_figures(runs[m], m, gait)
            figs[m]["speed_curve"] = {v: r.summary["steady_speed_mps"]
                                      for v, r in sides[m]["speeds"].items()}
            figs[m]["stop_on"] = gait_figures(sides[m]["speeds"][1.0], m, gait)
            figs[m]["stop_off"] = gait_figures(sides[m]["stop_off"], m, gait)
            tables[m] = dof.urdf_table(robots.get(m).urdf)
    except (ValueError, RuntimeError) as e:
        return _fail(str(e))
    files = [compare_figs.fig5(runs, out / "fig5_snapshots.png"),
             compare_figs.fig7(runs, figs, out / "fig7_cpg.png"),
             compare_figs.fig9(runs, out / "fig9_pitch_roll.png")]
    md = out / "summary.md"
    md.write_text(compare_md.summary(args, seconds, side_s, runs, sides, figs, tables, files))
    files = [md, *files]
    for m in models:
        r, f = runs[m].summary, figs[m]
        print(f"{m}: steady {r['steady_speed_mps']:.3f} m/s, period {f['period_s']:.3f} s, "
              f"duty {f['duty_factor']:.3f}, lag error {f['lag_error_deg']:.1f}°, fell {r['fell']}; "
              f"held/stroke {f['stop_on']['stop']['ratio']:.2f} (stop off "
              f"{f['stop_off']['stop']['ratio']:.2f}); Table I {tables[m]['counts']}")
    for p in files:
        print(p)
    if args.json:
        models_out = {}
        for m in models:
            s = dict(runs[m].summary)
            s["compare"] = {k: v for k, v in figs[m].items()}
            s["compare"]["table1"] = tables[m]["counts"]
            models_out[m] = s
        print(json.dumps(json_safe({"models": models_out, "files": [str(p) for p in files]})))
    return 0
