"""What `crawld tune` leaves in --out: trials.csv, Optuna's plots as PNGs, best.toml."""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

import optuna

from crawld.tools.tune import space

PLOTS = {  # file → optuna.visualization.matplotlib function
    "history.png": "plot_optimization_history",
    "importances.png": "plot_param_importances",
    "parallel_coordinate.png": "plot_parallel_coordinate",
}


def write_csv(study: optuna.Study, path: Path, keys: list[str], labels: list[str]) -> None:
    """One row per trial: state, value, the searched keys, each run's value, and why a trial
    was pruned (fell / below the median)."""
    cols = ["number", "state", "value", "default", "tuner", "fell", *keys,
            *(f"value[{lb}]" for lb in labels), "datetime_start", "duration_s"]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for t in study.get_trials(deepcopy=False):
            per = {r["case"]: r["value"] for r in t.user_attrs.get("runs", [])}
            w.writerow({
                "number": t.number, "state": t.state.name, "value": t.value,
                "default": bool(t.user_attrs.get("default", False)),
                "tuner": t.user_attrs.get("tuner", ""), "fell": t.user_attrs.get("fell", ""),
                **{k: t.params.get(k, "") for k in keys},
                **{f"value[{lb}]": per.get(lb, "") for lb in labels},
                "datetime_start": t.datetime_start.isoformat() if t.datetime_start else "",
                "duration_s": (round(t.duration.total_seconds(), 2) if t.duration else ""),
            })


def write_plots(study: optuna.Study, out: Path) -> tuple[list[Path], list[str]]:
    """Optuna's own matplotlib plots; one that cannot be drawn yet (e.g. importances from a
    single finished trial) is skipped with the reason. Returns (written, skipped reasons)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.visualization import matplotlib as ovm

    written, skipped = [], []
    if not study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)):
        return written, [f"{name}: no complete trial yet" for name in PLOTS]
    for name, fn in PLOTS.items():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # ExperimentalWarning: the API is Optuna's
                ax = getattr(ovm, fn)(study)
            fig = (ax.flat[0] if hasattr(ax, "flat") else ax).figure
            fig.set_size_inches(7, 4.5)
            fig.tight_layout()
            fig.savefig(out / name, dpi=100)
            plt.close(fig)
            written.append(out / name)
        except (ValueError, RuntimeError, ZeroDivisionError) as e:
            skipped.append(f"{name}: {e}")
            plt.close("all")
    return written, skipped


def write_best(study: optuna.Study, out: Path, base: dict, default_value) -> Path | None:
    try:
        best = study.best_trial
    except ValueError:  # no trial finished yet
        return None
    header = [f"crawld tune: study {study.study_name!r}, best of "
              f"{len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)))}"
              f" complete trials: trial {best.number}, value {best.value!r}"
              + (f" (default {default_value!r})" if default_value is not None else ""),
              "load it with `crawld sim --config best.toml` (the tune's own --config/--set "
              "are restated below)"]
    path = out / "best.toml"
    path.write_text(space.best_toml(base, best.params, header))
    return path
