"""`crawld tune`: the CPG's parameters tuned on Optuna (docs/tuning.md).

space (what is searched, checked against the config schema) · objectives (a run's value) ·
trial (one trial: runs, checkpoints, falls) · study (storage, workers, whose trials count) ·
report (trials.csv, plots, best.toml) · command (the CLI)."""
