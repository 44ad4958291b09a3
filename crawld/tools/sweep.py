"""`crawld sweep`: a speed × turn grid of lockstep PyBullet runs in parallel processes.

Each grid point is one crawld.tools.evaluate run (`crawld sim --link inproc`: the daemon's tick
and the bridge's world in one process, the same result as over zenoh for the same seed,
cfg.sim.seed) of --seconds. Speeds are not limited to the command
range: the sweep is how that range is measured. Writes into --out:
  sweep.csv             one row per point (the summary fields plus turn rate, period, duty,
                        phase-lag error and the pitch/roll limit-cycle variation)
  speed_vs_omega.png    steady speed against the stance frequency ω_stance/2π, one line per turn
  turn_rate_vs_turn.png turn rate against the turn command, one line per speed
"""

from __future__ import annotations

import csv
import math
from itertools import groupby
from operator import itemgetter
import multiprocessing
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from crawld.config import Config

COLUMNS = ("speed", "turn", "omega_stance", "omega_swing", "seed", "seconds", "distance_m",
           "lateral_m", "heading_change_deg", "steady_speed_mps", "turn_rate_dps", "yaw_rate_cmd_dps",
           "steering_saturated", "yaw_rate_window_dps", "steering_limit_frac", "fell",
           "max_roll_deg", "lag_RArm", "lag_LLeg", "lag_RLeg", "lag_error_deg", "period_s",
           "duty", "pitch_variation", "roll_variation")


def parse_list(text: str, name: str, lo: float, hi: float, lo_open: bool = False,
               kind: type = float) -> list:
    """'0.5,1,1.5' → [0.5, 1.0, 1.5] (kind int: integers), or a range of floats 'A:B:STEP'
    ('0.3:1.6:0.05', B included); every value finite and in range, else ValueError naming the
    option."""
    what, fmt = ("integers", str) if kind is int else ("numbers", lambda v: f"{v:g}")
    allowed = f"comma-separated {what} in {'(' if lo_open else '['}{fmt(lo)}, {fmt(hi)}]"
    if kind is float:
        allowed += " or A:B:STEP"
    try:
        if kind is float and ":" in text:
            a, b, step = (float(v) for v in text.split(":"))
            if not (math.isfinite(a) and math.isfinite(b) and step > 0 and b >= a):
                raise ValueError
            values = [round(a + k * step, 9) for k in range(int(math.floor((b - a) / step + 1e-6)) + 1)]
        else:
            values = [kind(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--{name} {text!r}: allowed: {allowed}") from None
    bad = [v for v in values if not (math.isfinite(v) and (lo < v if lo_open else lo <= v) and v <= hi)]
    if not values or bad:
        raise ValueError(f"--{name} {text!r}: allowed: {allowed}")
    return values


def point(cfg: Config, speed: float, turn: float, seconds: float, seed: int | None = None,
          engine: str = "pybullet") -> dict:
    """One grid point: a lockstep run and its row of COLUMNS."""
    from crawld.tools import evaluate
    from crawld.core import gaits, phase

    run = evaluate.run(cfg, seconds, seed=seed, speed=speed, turn=turn, engine=engine)
    s, t, y = run.summary, run.t, run.y
    half = len(t) // 2
    lags = s["phase_lags_deg"]
    row = {
        "speed": speed, "turn": turn,
        "omega_stance": speed * cfg.cpg.omega_stance, "omega_swing": speed * cfg.cpg.omega_swing,
        "seed": s["seed"], "seconds": seconds,
        **{k: s[k] for k in ("distance_m", "lateral_m", "heading_change_deg", "steady_speed_mps",
                             "fell", "max_roll_deg")},
        "turn_rate_dps": s["yaw_rate_dps"],  # ground truth, over whole cycles (crawld.telemetry.summary)
        **{k: s[k] for k in ("yaw_rate_cmd_dps", "steering_saturated", "yaw_rate_window_dps",
                             "steering_limit_frac")},
        **{f"lag_{k}": lags.get(k, math.nan) for k in ("RArm", "LLeg", "RLeg")},
        "lag_error_deg": phase.lag_error(lags, gaits.expected_lags(cfg.cpg.gait)) if lags else math.nan,
        "period_s": phase.period(t, y[:, 0], since=t[half]),
        "duty": phase.duty_factor(t, y[:, 0], since=t[half]),
        # None under two whole cycles (stalled or fallen): no limit cycle
        **{k: math.nan if s[k] is None else s[k] for k in ("pitch_variation", "roll_variation")},
    }
    return row


def _job(args) -> dict:
    return point(*args)


def stable(row: dict, lag_tol_deg: float = 10.0) -> bool:
    """A run that crawls: no fall, forward, and phase-locked to its gait within lag_tol_deg."""
    lag = row["lag_error_deg"]
    return (not row["fell"] and row["steady_speed_mps"] is not None
            and row["steady_speed_mps"] > 0 and math.isfinite(lag) and lag <= lag_tol_deg)


def stable_range(rows: list[dict], around: float = 1.0) -> tuple[float, float] | None:
    """The widest run of consecutive swept speeds, every turn and seed of each stable, that
    contains `around` (the configured gait) — or, without it, the widest run. None if none."""
    speeds = sorted({r["speed"] for r in rows})
    ok = [(v, all(stable(r) for r in rows if r["speed"] == v)) for v in speeds]
    runs = []
    for good, group in groupby(ok, key=itemgetter(1)):
        vs = [v for v, _ in group]
        if good:
            runs.append((vs[0], vs[-1]))
    if not runs:
        return None
    having = [r for r in runs if r[0] <= around <= r[1]]
    return having[0] if having else max(runs, key=lambda r: r[1] - r[0])


def tracked(row: dict) -> bool:
    """The steering acceptance for one run: mean yaw rate over the second half within ±25 % of
    the set-point (or ±0.3 °/s, whichever is larger), never the wrong sense; no fall."""
    want, got = row.get("yaw_rate_cmd_dps"), row["turn_rate_dps"]
    if want is None or row["fell"] or not math.isfinite(got):
        return False
    if want != 0 and got * want <= 0:
        return False
    return abs(got - want) <= max(0.25 * abs(want), 0.3)


def tracking_table(rows: list[dict]) -> str:
    """Markdown: per speed and turn, the set-point and each seed's measured yaw rate (°/s);
    ✗ marks a run outside `tracked`, S one whose summary says steering_saturated."""
    seeds = sorted({r["seed"] for r in rows})
    head = ("| speed | turn | set-point °/s | " + " | ".join(f"seed {n}" for n in seeds)
            + " | steady m/s |\n|---|---|---|" + "---|" * len(seeds) + "---|")
    lines = [head]
    for (sp, t), rs in groupby(sorted(rows, key=lambda r: (r["speed"], r["turn"], r["seed"])),
                               key=lambda r: (r["speed"], r["turn"])):
        rs = list(rs)
        want = rs[0].get("yaw_rate_cmd_dps")
        cells = [f"{r['turn_rate_dps']:+.2f}{'' if tracked(r) else ' ✗'}"
                 f"{' S' if r.get('steering_saturated') else ''}" for r in rs]
        v = np.mean([r["steady_speed_mps"] for r in rs])
        lines.append(f"| {sp:g} | {t:+g} | {'—' if want is None else f'{want:+.2f}'} | "
                     + " | ".join(cells) + f" | {v:.3f} |")
    return "\n".join(lines)


def _mean_by(rows: list[dict], key: str, group: str, value: str) -> list[tuple[float, float, float, bool]]:
    """Seeds averaged: per `group` value, sorted by `key`: (group, key, mean value, any fell)."""
    out = []
    for g in sorted({r[group] for r in rows}):
        for k in sorted({r[key] for r in rows if r[group] == g}):
            rs = [r for r in rows if r[group] == g and r[key] == k]
            vs = [r[value] for r in rs if r[value] is not None]
            out.append((g, k, float(np.mean(vs)) if vs else math.nan, any(r["fell"] for r in rs)))
    return out


def write_csv(rows: list[dict], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (round(v, 5) if isinstance(v, float) else v) for k, v in r.items()})


def plot(rows: list[dict], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    hz = {r["speed"]: r["omega_stance"] / (2 * math.pi) for r in rows}
    fig, ax = plt.subplots(figsize=(6, 4))
    by_turn = _mean_by(rows, "speed", "turn", "steady_speed_mps")
    for turn in sorted({g for g, *_ in by_turn}):
        pts = [(hz[k], v, fell) for g, k, v, fell in by_turn if g == turn]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=f"turn {turn:+g}")
        fell = [(f, v) for f, v, fl in pts if fl]
        if fell:
            ax.plot(*zip(*fell), "kx", ms=10)
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlabel("ω_stance / 2π (Hz)")
    ax.set_ylabel("steady speed (m/s)")
    ax.set_title("Speed vs ω (× = fell)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "speed_vs_omega.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    by_speed = _mean_by(rows, "turn", "speed", "turn_rate_dps")
    for speed in sorted({g for g, *_ in by_speed}):
        pts = [(k, v) for g, k, v, _ in by_speed if g == speed]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=f"speed {speed:g}")
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlabel("turn command (+1 = full left)")
    ax.set_ylabel("turn rate, second half (°/s, left +)")
    ax.set_title("Turn rate vs turn")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "turn_rate_vs_turn.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths


def main(args, cfg: Config) -> int:
    from tqdm import tqdm

    try:
        speeds = parse_list(args.speeds, "speeds", 0.0, 10.0, lo_open=True)
        turns = parse_list(args.turns, "turns", -1.0, 1.0)
        seeds = ([cfg.sim.seed] if args.seeds is None
                 else parse_list(args.seeds, "seeds", 0, 2**31 - 1, kind=int))
        if not (math.isfinite(args.seconds) and 2.0 <= args.seconds <= 3600):
            raise ValueError(f"--seconds {args.seconds}: allowed: 2 to 3600")
        if not 1 <= args.jobs <= 64:
            raise ValueError(f"--jobs {args.jobs}: allowed: 1 to 64")
    except ValueError as e:
        print(f"crawld sweep: {e}", file=sys.stderr)
        return 1
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    engine = getattr(args, "engine", "pybullet")
    grid = [(cfg, s, t, args.seconds, n, engine) for s in speeds for t in turns for n in seeds]
    rows = []
    # spawn: workers start clean (no inherited threads or PyBullet state)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(args.jobs, len(grid)), mp_context=ctx) as ex:
        futures = [ex.submit(_job, g) for g in grid]
        for fut in tqdm(as_completed(futures), total=len(futures), desc="sweep", unit="run",
                        file=sys.stderr):
            rows.append(fut.result())
    rows.sort(key=lambda r: (r["speed"], r["turn"], r["seed"]))
    write_csv(rows, out / "sweep.csv")
    figs = plot(rows, out)
    for r in rows:
        print(f"speed {r['speed']:g} turn {r['turn']:+g} seed {r['seed']}: "
              f"{r['steady_speed_mps'] or math.nan:+.3f} m/s, turn rate {r['turn_rate_dps']:+.2f} °/s, "
              f"lag error {r['lag_error_deg']:.1f}°, fell {r['fell']}")
    rng = stable_range(rows)
    print("stable speed range (no fall, forward, lags within 10°, every turn and seed): "
          + (f"[{rng[0]:g}, {rng[1]:g}]" if rng else "none"))
    if cfg.turn.control == "closed":
        table = tracking_table(rows)
        (out / "tracking.md").write_text(table + "\n")
        print("yaw-rate tracking (✗: outside ±25 % / ±0.3 °/s or the wrong sense):\n" + table)
    print(f"wrote {out / 'sweep.csv'}, " + ", ".join(str(p) for p in figs))
    return 0
