"""`crawld report FILE.rrd --out DIR`: the paper's figures from a crawld recording.

Reads the recording back with Rerun's own reader (rerun.chunk.RrdReader) and writes, with
matplotlib (Agg), PNGs in the manner of the paper: fig3 (x–y phase portraits of the four cells),
fig7 (x and y of the cells over time), fig8 (torso path in the plane and heading), fig9 (torso
pitch and roll over time, pitch versus roll with its limit cycle), plus summary.md with the
run's numbers. Entity paths are crawld.telemetry.stream's.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crawld.core import phase, stability
from crawld.telemetry import summary
from crawld.telemetry import stream as tm
from crawld.core.gaits import LIMBS

COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"]  # LArm RArm LLeg RLeg, as in the viewer
FIG7_WINDOW_S = 10.0  # the paper's Fig 7 shows a few cycles, not a whole run


@dataclass
class Series:
    tick: np.ndarray  # (N,) int
    t: np.ndarray  # (N,) s
    v: np.ndarray  # (N, k)


_TRANSFORM = ("Transform3D:translation", "Transform3D:quaternion")  # 3 + 4 values per row
# What read() takes from each entity by default (the report's needs).
DEFAULT_ENTITIES = (tm.CPG_X, tm.CPG_Y, tm.ROLL, tm.PITCH, tm.YAW, tm.SPEED, tm.TURN, tm.JITTER,
                    tm.COMPUTE, tm.DROPS, tm.TORSO, tm.POSE)


def _components(entity: str) -> tuple[str, ...]:
    if entity == tm.POSE or entity.startswith(tm.JOINT_TF.format(joint="")):
        return _TRANSFORM
    if entity == tm.TORSO:
        return ("Points3D:positions",)
    return ("Scalars:scalars",)


def _values(col, n: int) -> np.ndarray:
    """(n, k) floats from a list<…> component column (k values per row)."""
    import pyarrow.types as pat

    arr = col
    while pat.is_list(arr.type) or pat.is_large_list(arr.type) or pat.is_fixed_size_list(arr.type):
        arr = arr.flatten()
    return arr.to_numpy(zero_copy_only=False).astype(float).reshape(n, -1)


def read(path: str | Path, entities=DEFAULT_ENTITIES) -> dict[str, Series]:
    """The temporal rows of the given entities, sorted by tick. Missing entities are absent."""
    import warnings

    from rerun.chunk import RrdReader

    parts: dict[str, list] = {}
    with warnings.catch_warnings():  # a run that died, or a stream being saved, has no footer
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        chunks = list(RrdReader(str(path)).stream())
    for chunk in chunks:
        e = chunk.entity_path
        if e not in entities or chunk.is_static or chunk.num_rows == 0:
            continue
        rb = chunk.to_record_batch()
        names = rb.schema.names
        comps = _components(e)
        if "tick" not in names or any(c not in names for c in comps):
            continue
        n = rb.num_rows
        tick = np.asarray(rb.column("tick"), dtype=np.int64)
        t = rb.column("sim_time").cast("int64").to_numpy(zero_copy_only=False) / 1e9
        v = np.hstack([_values(rb.column(c), n) for c in comps])
        parts.setdefault(e, []).append((tick, t, v))
    out = {}
    for e, ps in parts.items():
        tick = np.concatenate([p[0] for p in ps])
        order = np.argsort(tick, kind="stable")
        out[e] = Series(tick[order], np.concatenate([p[1] for p in ps])[order],
                        np.vstack([p[2] for p in ps])[order])
    return out


def _at(s: Series, ticks: np.ndarray) -> np.ndarray:
    """Rows of s at the given ticks (which s must hold)."""
    return s.v[np.searchsorted(s.tick, ticks)]


def _common_ticks(*series: Series) -> np.ndarray:
    ticks = series[0].tick
    for s in series[1:]:
        ticks = np.intersect1d(ticks, s.tick)
    return ticks


def analyse(data: dict[str, Series]) -> dict:
    """The run's numbers from a read() result (NaN / None where the recording lacks the data)."""
    for e in (tm.CPG_X, tm.CPG_Y, tm.PITCH, tm.ROLL):
        if e not in data:
            raise ValueError(f"recording has no {e} entity (not a crawld telemetry recording?)")
    cy, pitch, roll = data[tm.CPG_Y], data[tm.PITCH], data[tm.ROLL]
    t = cy.t
    dur = float(t[-1] - t[0]) if t.size > 1 else 0.0
    res: dict = {"duration_s": round(dur, 3), "samples": int(t.size),
                 "decimation": int(np.median(np.diff(cy.tick))) if t.size > 1 else 1}
    if tm.TORSO in data and tm.POSE in data:
        ticks = _common_ticks(data[tm.TORSO], data[tm.POSE], roll, cy)
        if ticks.size > 1:
            pose = np.hstack([_at(data[tm.TORSO], ticks), _at(data[tm.POSE], ticks)[:, 3:7]])
            tt = data[tm.TORSO].t[np.searchsorted(data[tm.TORSO].tick, ticks)]
            res.update(summary.summarize(tt, pose, np.radians(_at(roll, ticks)[:, 0]),
                                         _at(cy, ticks)))
    if "phase_lags_deg" not in res:
        half = float(t[t.size // 2]) if t.size else 0.0
        res["phase_lags_deg"] = {k: round(v, 2) for k, v in phase.phase_lags(t, cy.v, half).items()}
    res["limit_cycle"] = limit_cycle(data)
    if tm.DROPS in data:
        res["telemetry_drops"] = int(data[tm.DROPS].v[-1, 0])
    for e, key in ((tm.JITTER, "jitter_us"), (tm.COMPUTE, "compute_us")):
        if e in data:
            v = data[e].v[:, 0]
            res[key] = {"p50": round(float(np.percentile(v, 50)), 2),
                        "p99": round(float(np.percentile(v, 99)), 2), "max": round(float(v.max()), 2)}
    return res


def limit_cycle(data: dict[str, Series]) -> dict | None:
    """stability.limit_cycle of torso pitch/roll cut at LArm's swing onsets, skipping the first
    third of the run (at most 10 s) as transient; None with too few cycles."""
    cy, pitch, roll = data[tm.CPG_Y], data[tm.PITCH], data[tm.ROLL]
    ticks = _common_ticks(cy, pitch, roll)
    if ticks.size < 4:
        return None
    t = cy.t[np.searchsorted(cy.tick, ticks)]
    skip = min(10.0, (t[-1] - t[0]) / 3)
    try:
        return stability.limit_cycle(t, _at(pitch, ticks)[:, 0], _at(roll, ticks)[:, 0],
                                     onsets=phase.swing_onsets(t, _at(cy, ticks)[:, 0]),
                                     skip_s=skip)
    except ValueError:
        return None


# --- figures ---------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fig3(data: dict[str, Series], out: Path) -> Path:
    plt = _plt()
    cx, cy = data[tm.CPG_X], data[tm.CPG_Y]
    fig, axes = plt.subplots(2, 2, figsize=(8, 8), dpi=100)
    half = cx.t.size // 3
    for i, (ax, limb) in enumerate(zip(axes.ravel(), LIMBS)):
        ax.plot(cx.v[:half, i], cy.v[:half, i], color="0.75", lw=0.8, label="transient")
        ax.plot(cx.v[half:, i], cy.v[half:, i], color=COLORS[i], lw=1.4, label="after")
        ax.axhline(0, color="0.5", lw=0.6, ls=":")
        ax.set(title=f"{limb}", xlabel="x", ylabel="y")
        ax.set_aspect("equal", adjustable="datalim")
        ax.text(0.02, 0.97, "stance (y > 0)", transform=ax.transAxes, va="top", fontsize=8)
        ax.text(0.02, 0.03, "swing (y < 0)", transform=ax.transAxes, va="bottom", fontsize=8)
    fig.suptitle("CPG limit cycles, x versus y of each cell (cf. paper Fig 3)")
    fig.tight_layout()
    return _save(fig, out / "fig3_phase_portraits.png")


def fig7(data: dict[str, Series], out: Path) -> Path:
    plt = _plt()
    cx, cy = data[tm.CPG_X], data[tm.CPG_Y]
    sel = cx.t >= cx.t[-1] - FIG7_WINDOW_S
    fig, axes = plt.subplots(4, 1, figsize=(10, 8), dpi=100, sharex=True)
    for i, (ax, limb) in enumerate(zip(axes, LIMBS)):
        ax.plot(cx.t[sel], cx.v[sel, i], color=COLORS[i], lw=1.4, label="x")
        ax.plot(cy.t[sel], cy.v[sel, i], color=COLORS[i], lw=1.0, ls="--", label="y")
        ax.axhline(0, color="0.5", lw=0.6, ls=":")
        ax.set_ylabel(limb)
    axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize=8, ncol=2, frameon=False)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"CPG outputs of the four cells, last {FIG7_WINDOW_S:g} s (cf. paper Fig 7)")
    fig.tight_layout()
    return _save(fig, out / "fig7_cpg.png")


def fig8(data: dict[str, Series], out: Path) -> Path | None:
    if tm.TORSO not in data or tm.POSE not in data or data[tm.TORSO].t.size < 2:
        return None
    plt = _plt()
    tor = data[tm.TORSO]
    quat = _at(data[tm.POSE], tor.tick)[:, 3:7]
    hd = np.unwrap(summary.heading(quat))
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 5), dpi=100, gridspec_kw={"width_ratios": [3, 2]})
    a.plot(tor.v[:, 0], tor.v[:, 1], color="k", lw=1.2)
    a.plot(*tor.v[0, :2], "o", color="#2ca02c", label="start")
    a.plot(*tor.v[-1, :2], "s", color="#d62728", label="end")
    step = max(1, tor.t.size // 12)
    span = max(np.ptp(tor.v[:, 0]), np.ptp(tor.v[:, 1]), 0.05)
    a.quiver(tor.v[::step, 0], tor.v[::step, 1], np.cos(hd[::step]), np.sin(hd[::step]),
             angles="xy", scale_units="xy", scale=12 / span, width=0.004, color="#1f77b4",
             label="heading")
    a.set(xlabel="x (m)", ylabel="y (m)", title="Torso path seen from above")
    a.set_aspect("equal", adjustable="datalim")
    a.legend(fontsize=8)
    b.plot(tor.t, np.degrees(hd - hd[0]), color="#1f77b4")
    b.set(xlabel="time (s)", ylabel="heading change (deg, CCW +)", title="Heading")
    fig.suptitle("Crawling trajectory (cf. paper Fig 8)")
    fig.tight_layout()
    return _save(fig, out / "fig8_trajectory.png")


def limit_cycle_axes(pr, ph, lc: dict | None) -> None:
    """Draw a limit cycle (stability.limit_cycle, degrees): its cycles and mean on the pitch
    versus roll axes pr, the mean cycle ± sd against phase on ph (`crawld compare` too)."""
    if lc is None:
        ph.text(0.5, 0.5, "too few whole cycles for the limit cycle", ha="center",
                transform=ph.transAxes)
        return
    for k, (p, r) in enumerate(zip(lc["pitch_cycles"], lc["roll_cycles"])):
        pr.plot(p, r, color="#1f77b4", lw=0.5, alpha=0.4, label="cycles" if k == 0 else None)
    pm, rm = lc["pitch_mean"], lc["roll_mean"]
    pr.plot(np.append(pm, pm[0]), np.append(rm, rm[0]), color="red", lw=2.2,
            label="limit cycle (mean)")
    for name, c in (("pitch", "#1f77b4"), ("roll", "#ff7f0e")):
        m, sd = lc[f"{name}_mean"], lc[f"{name}_cycles"].std(axis=0)
        m = m - m.mean()  # about its mean, so pitch (≈ 30° nose-up) and roll share an axis
        ph.plot(lc["phase"], m, color=c, label=f"{name}: variation {lc[f'{name}_variation']:.2f}")
        ph.fill_between(lc["phase"], m - sd, m + sd, color=c, alpha=0.25)
    ph.set(xlabel="phase of LArm cycle", ylabel="angle about cycle mean (deg)",
           title=f"Mean cycle ± sd over {len(lc['pitch_cycles'])} cycles")
    ph.legend(fontsize=8)


def fig9(data: dict[str, Series], lc: dict | None, out: Path) -> Path:
    plt = _plt()
    pitch, roll = data[tm.PITCH], data[tm.ROLL]
    fig = plt.figure(figsize=(11, 8), dpi=100)
    top = fig.add_subplot(2, 1, 1)
    top.plot(pitch.t, pitch.v[:, 0], label="pitch", color="#1f77b4")
    top.plot(roll.t, roll.v[:, 0], label="roll", color="#ff7f0e")
    top.set(xlabel="time (s)", ylabel="angle (deg)", title="Torso pitch and roll")
    top.legend(fontsize=8)
    pr = fig.add_subplot(2, 2, 3)
    ticks = _common_ticks(pitch, roll)
    pr.plot(_at(pitch, ticks)[:, 0], _at(roll, ticks)[:, 0], color="0.7", lw=0.6, label="all")
    ph = fig.add_subplot(2, 2, 4)
    limit_cycle_axes(pr, ph, lc)
    pr.set(xlabel="pitch (deg)", ylabel="roll (deg)", title="Pitch versus roll")
    pr.legend(fontsize=8)
    fig.suptitle("Whole-body stability: torso pitch and roll (cf. paper Fig 9)")
    fig.tight_layout()
    return _save(fig, out / "fig9_pitch_roll.png")


def _save(fig, path: Path) -> Path:
    fig.savefig(path)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def _fmt(v, unit: str = "", nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return f"{v:.{nd}f}{unit}"


def summary_md(rrd: str, res: dict, figs: list[Path]) -> str:
    lc = res.get("limit_cycle")
    lags = res.get("phase_lags_deg", {})
    rows = [
        ("recording", f"`{rrd}`"),
        ("duration", _fmt(res["duration_s"], " s", 2)),
        ("logged samples (decimation)", f"{res['samples']} (every {res['decimation']} tick)"),
        ("distance along initial heading", _fmt(res.get("distance_m"), " m")),
        ("lateral (left +)", _fmt(res.get("lateral_m"), " m")),
        ("mean speed", _fmt(res.get("speed_mps"), " m/s", 4)),
        ("steady speed (second half)", _fmt(res.get("steady_speed_mps"), " m/s", 4)),
        ("heading change (CCW +)", _fmt(res.get("heading_change_deg"), "°", 2)),
        ("max roll (absolute)", _fmt(res.get("max_roll_deg"), "°", 2)),
    ]
    rows += [(f"phase lag {k} behind LArm", _fmt(phase.round_lag(v, 1), "°", 1))
             for k, v in lags.items()]
    if lc is not None:
        rows += [("limit cycles analysed", f"{len(lc['pitch_cycles'])} (period {lc['period_s']:.3f} s)"),
                 ("pitch cycle-to-cycle variation", _fmt(lc["pitch_variation"], "", 3)),
                 ("roll cycle-to-cycle variation", _fmt(lc["roll_variation"], "", 3))]
    else:
        rows.append(("limit cycle", "n/a (fewer than 2 whole cycles after the transient)"))
    for key in ("jitter_us", "compute_us"):
        if key in res:
            s = res[key]
            rows.append((f"loop {key[:-3]} (logged ticks)",
                         f"p50 {s['p50']} µs, p99 {s['p99']} µs, max {s['max']} µs"))
    if "telemetry_drops" in res:
        rows.append(("telemetry drops", str(res["telemetry_drops"])))
    lines = ["# crawld run report", "", "| quantity | value |", "| --- | --- |"]
    lines += [f"| {k} | {v} |" for k, v in rows]
    lines += ["", "Variation = RMS(cycle − mean cycle) / RMS amplitude of the mean cycle "
              "(crawld.core.stability); cycles cut at LArm swing onsets.", ""]
    lines += [f"![{p.stem}]({p.name})" for p in figs]
    return "\n".join(lines) + "\n"


def make(rrd: str | Path, out: str | Path) -> tuple[list[Path], dict]:
    """Write the figures and summary.md for one recording; returns (PNG paths, numbers)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    data = read(rrd)
    res = analyse(data)
    lc = res["limit_cycle"]
    figs = [fig3(data, out), fig7(data, out)]
    f8 = fig8(data, out)
    figs += [f8] if f8 else []
    figs.append(fig9(data, lc, out))
    (out / "summary.md").write_text(summary_md(str(rrd), res, figs))
    return figs, res


def main(args, cfg) -> int:
    rrd = Path(args.rrd)
    if not rrd.is_file():
        print(f"report: {rrd}: no such file", file=sys.stderr)
        return 1
    try:
        figs, res = make(rrd, args.out)
    except (ValueError, OSError) as e:
        print(f"report: {rrd}: {e}", file=sys.stderr)
        return 1
    for p in figs:
        print(p)
    print(Path(args.out) / "summary.md")
    return 0
