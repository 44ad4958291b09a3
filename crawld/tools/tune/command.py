"""`crawld tune`: the command. Checks every option before anything runs, opens (or joins) the
study, runs this tuner's missing trials in --workers processes with a progress bar, then writes
--out and, with --json, ends with {"study", "storage", "trials", "best_value", "best_params",
"default_value"}."""

from __future__ import annotations

import fcntl
import json
import math
import queue
import signal
import sys
from pathlib import Path

from crawld.config import Config
from crawld.tools import evaluate
from crawld.tools.tune import objectives, report, space
from crawld.tools.tune.trial import Spec


def _check(args, cfg: Config) -> tuple[Spec, str]:
    """The run's Spec and storage URL, or ValueError naming the option and what is allowed."""
    if args.objective not in objectives.NAMES:
        raise ValueError(f"--objective {args.objective}: allowed: {', '.join(objectives.NAMES)}")
    if args.objective == "tracking" and cfg.turn.control != "closed":
        raise ValueError("--objective tracking: needs turn.control = \"closed\" (a yaw-rate "
                         f"set-point to track), the config has {cfg.turn.control!r}")
    if not (math.isfinite(args.seconds) and evaluate.MIN_SCORED_S <= args.seconds <= 3600):
        raise ValueError(f"--seconds {args.seconds}: allowed: {evaluate.MIN_SCORED_S:g} to 3600 "
                         "(a shorter run has no steady crawl to score)")
    if not 0 <= args.trials <= 100000:
        raise ValueError(f"--trials {args.trials}: allowed: 0 to 100000")
    if not 1 <= args.workers <= 64:
        raise ValueError(f"--workers {args.workers}: allowed: 1 to 64")
    params = space.parse_params(args.param)
    seeds = [cfg.sim.seed] if args.seeds is None else space.parse_seeds(args.seeds)
    base = space.base_data(args.config, args.set)
    floors = space.parse_floors(args.floor, base)
    out = Path(args.out)
    url = args.storage or f"sqlite:///{out.resolve() / 'study.db'}"
    from crawld.tools.tune.study import tuner_id

    spec = Spec(args.objective, params, seeds, floors, args.seconds,
                getattr(args, "engine", "pybullet"), base, tuner_id(out))
    return spec, url


def _lock(out: Path):
    """One live tuner per --out: its trials' bookkeeping (and files) are this process's."""
    f = open(out / ".tune.lock", "w")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise ValueError(f"--out {out}: another crawld tune is running with this --out; "
                         "allowed: one at a time per folder") from None
    return f


def _run(procs, events, bar, study) -> None:
    """Follow the workers until they end: one bar step per finished trial, best so far."""
    while any(p.is_alive() for p in procs) or not events.empty():
        try:
            number, state, value, fell = events.get(timeout=0.5)
        except queue.Empty:
            continue
        if state in ("COMPLETE", "PRUNED"):
            bar.update(1)
        try:
            best = study.best_trial
            bar.set_postfix_str(f"best {best.value:.4g} (trial {best.number})")
        except ValueError:
            pass  # nothing complete yet
        if state == "FAIL":
            bar.write(f"trial {number} failed (it does not count; run the command again)",
                      file=sys.stderr)


def _stop(procs) -> None:
    """Ctrl-C / SIGTERM: each worker ends its trial (marked FAIL, or finished) and exits."""
    for p in procs:
        if p.is_alive():
            p.terminate()  # SIGTERM: the worker's first signal ends its trial, later ones ignored
    for p in procs:
        p.join(60)
        if p.is_alive():
            p.kill()
            p.join()


def main(args, cfg: Config) -> int:
    from tqdm import tqdm

    from crawld.tools.tune import study as st

    st.quiet()
    try:
        spec, url = _check(args, cfg)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        lock = _lock(out)
        study, created = st.open_study(url, args.study, args.sampler, spec.key())
    except (ValueError, OSError) as e:
        print(f"crawld tune: {e}", file=sys.stderr)
        return 1
    default = space.current(cfg, spec.params)
    for why in space.outside(spec.params, default):
        print(f"note: {why}; trial 0 runs the config in effect as the baseline all the same",
              file=sys.stderr)
    failed = st.fail_left_running(study, spec.tuner)
    if failed:
        print(f"failed {failed} trial(s) a killed run left running; they do not count",
              file=sys.stderr)
    st.ensure_default(study, default, created)
    done = len(st.mine(study, spec.tuner))
    todo = max(args.trials - done, 0)
    interrupted = []

    def on_signal(signum, _frame):
        interrupted.append(signum)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        raise KeyboardInterrupt

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    procs = []
    bar = tqdm(total=args.trials, initial=min(done, args.trials), desc=f"tune {args.study}",
               unit="trial", file=sys.stderr, dynamic_ncols=True)
    try:
        if todo:
            procs, events, _slots = st.start_workers(min(args.workers, todo), spec, url, args.study,
                                             args.sampler, todo)
            _run(procs, events, bar, study)
    except KeyboardInterrupt:
        _stop(procs)
    finally:
        for p in procs:
            p.join()
        bar.close()
    # every worker has ended: a trial of ours still RUNNING was cut short outside its
    # objective (a Ctrl-C while Optuna was creating or tagging it), and nothing will end it
    st.fail_left_running(study, spec.tuner)
    return _finish(args, spec, url, study, out, lock, interrupted)


def _finish(args, spec: Spec, url: str, study, out: Path, lock, interrupted) -> int:
    from crawld.tools.tune import study as st

    trials = study.get_trials(deepcopy=False)
    by = {s: sum(t.state.name == s for t in trials) for s in ("COMPLETE", "PRUNED", "FAIL")}
    d = st.default_trial(study)
    default_value = d.value if d is not None else None
    try:
        best = study.best_trial
        best_value, best_params = best.value, best.params
    except ValueError:
        best, best_value, best_params = None, None, {}
    labels = [c.label for c in spec.cases()]
    report.write_csv(study, out / "trials.csv", [p.key for p in spec.params], labels)
    plots, skipped = report.write_plots(study, out)
    toml = report.write_best(study, out, spec.base, default_value)
    lock.close()
    mine = len(st.mine(study, spec.tuner))
    print(f"study {args.study} ({st.shown(url)}): {by['COMPLETE'] + by['PRUNED']} trials "
          f"({by['COMPLETE']} complete, {by['PRUNED']} pruned; {by['FAIL']} failed, not counted); "
          f"this tuner {mine} of {args.trials}")
    if best is not None:
        gain = (f", {100 * (best_value / default_value - 1):+.1f} % on the default"
                if default_value and default_value > 0 and best_value is not None else "")
        print(f"best {spec.objective} {best_value:.5g} (trial {best.number}: "
              + ", ".join(f"{k}={v:.6g}" for k, v in best_params.items())
              + f"); default {default_value if default_value is None else f'{default_value:.5g}'}"
              + gain)
    for s in skipped:
        print(f"plot skipped: {s}")
    files = [out / "trials.csv", *plots] + ([toml] if toml else [])
    print("wrote " + ", ".join(str(p) for p in files))
    if interrupted:
        print(f"interrupted by {signal.Signals(interrupted[0]).name}: the same command resumes",
              file=sys.stderr)
    if args.json:
        print(json.dumps({"study": args.study, "storage": st.shown(url),
                          "trials": by["COMPLETE"] + by["PRUNED"], "best_value": best_value,
                          "best_params": best_params, "default_value": default_value}))
    if interrupted:
        return 128 + interrupted[0]
    if mine < args.trials:  # trials that raised: FAIL, not counted; say so and fail the command
        print(f"crawld tune: {args.trials - mine} trial(s) failed; the same command runs them "
              "again", file=sys.stderr)
        return 1
    return 0
