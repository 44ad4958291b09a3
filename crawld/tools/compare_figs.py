"""`crawld compare`'s figures, each robot's from its own run (matplotlib Agg, the plotting
helpers of crawld.telemetry.report):
- fig5: frames of each robot through one crawl cycle (crawld.tools.snapshots);
- fig7: the four main joints' measured angles and the CPG x of both robots over the same
  number of their own cycles, time in cycles so the two cadences line up (paper Fig 7);
- fig9: each robot's torso pitch versus roll and its mean cycle (paper Fig 9).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crawld import robots
from crawld.core import phase, stability
from crawld.core.gaits import LIMBS
from crawld.telemetry import report
from crawld.tools.evaluate import Run

CYCLES = 3  # fig7: the last CYCLES whole LArm cycles of each run
ROBOT_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"]


def fig5(runs: dict[str, Run], path: Path) -> Path:
    from crawld.tools import snapshots

    plt = report._plt()
    k = 4
    fig, axes = plt.subplots(len(runs), k, figsize=(3.2 * k, 2.9 * len(runs)), dpi=100,
                             squeeze=False)
    for row, (m, run) in zip(axes, runs.items()):
        times = snapshots.cycle_times(run.t, run.y[:, 0], k)
        imgs = snapshots.frames(robots.get(m), run.t, run.pose, run.q, times)
        t0 = times[0]
        for j, (ax, img, s) in enumerate(zip(row, imgs, times)):
            ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{m}, t = {s:.2f} s", fontsize=9)
        row[0].set_ylabel(m, fontsize=11)
    fig.suptitle("Crawling through one LArm cycle, replayed from the runs (cf. paper Fig 5)")
    fig.tight_layout()
    return report._save(fig, path)


def _last_cycles(run: Run, n: int = CYCLES) -> tuple[np.ndarray, np.ndarray, float]:
    """(mask, time in cycles from the first onset, period) of the last n whole LArm cycles
    (fewer if the run has fewer; the whole run without one)."""
    on = phase.swing_onsets(run.t, run.y[:, 0])
    if on.size < 2:
        per = float(run.t[-1] - run.t[0]) or 1.0
        return np.ones(run.t.size, bool), (run.t - run.t[0]) / per, per
    on = on[-(n + 1):]
    per = float(np.mean(np.diff(on)))
    sel = (run.t >= on[0]) & (run.t <= on[-1])
    return sel, (run.t - on[0]) / per, per


def fig7(runs: dict[str, Run], figs: dict[str, dict], path: Path) -> Path:
    plt = report._plt()
    fig, axes = plt.subplots(len(LIMBS), 2, figsize=(12, 9), dpi=100, sharex=True)
    for c, (m, run) in enumerate(runs.items()):
        r = robots.get(m)
        color = ROBOT_COLORS[c % len(ROBOT_COLORS)]
        sel, cyc, per = _last_cycles(run)
        for i, limb in enumerate(LIMBS):
            joint = r.main_joint[limb]
            q = np.degrees(run.q[sel, r.index[joint]])
            axes[i, 0].plot(cyc[sel], q - q.mean(), color=color, lw=1.4,
                            label=f"{m} {joint} (mean {q.mean():+.0f}°)")
            axes[i, 1].plot(cyc[sel], run.x[sel, i], color=color, lw=1.4,
                            label=f"{m}, period {per:.2f} s")
            axes[i, 1].plot(cyc[sel], run.y[sel, i], color=color, lw=0.8, ls="--")
            axes[i, 0].set_ylabel(f"{limb}\nangle − mean (deg)")
            axes[i, 1].set_ylabel(f"{limb}\nCPG x (y dashed)")
            for ax in axes[i]:
                ax.axhline(0, color="0.6", lw=0.5, ls=":")
                ax.legend(fontsize=7, loc="upper right")
    axes[0, 0].set_title("measured main joint")
    axes[0, 1].set_title("CPG cell")
    for ax in axes[-1]:
        ax.set_xlabel("time (cycles of each robot's LArm, from a swing onset)")
    fig.suptitle(f"The four main joints over the last {CYCLES} cycles of each run (cf. paper Fig 7)")
    fig.tight_layout()
    return report._save(fig, path)


def limit_cycle_deg(run: Run) -> dict | None:
    """stability.limit_cycle of torso pitch/roll in degrees, cut at LArm's swing onsets, after
    min(10 s, a third of the run); None with fewer than 2 whole cycles."""
    skip = min(10.0, float(run.t[-1] - run.t[0]) / 3)
    try:
        return stability.limit_cycle(run.t, np.degrees(run.imu[:, 1]), np.degrees(run.imu[:, 0]),
                                     onsets=phase.swing_onsets(run.t, run.y[:, 0]), skip_s=skip)
    except ValueError:
        return None


def fig9(runs: dict[str, Run], path: Path) -> Path:
    plt = report._plt()
    n = len(runs)
    fig, axes = plt.subplots(2, n, figsize=(max(5.5 * n, 8.0), 8.5), dpi=100, squeeze=False)
    for c, (m, run) in enumerate(runs.items()):
        pr, ph = axes[0, c], axes[1, c]
        pr.plot(np.degrees(run.imu[:, 1]), np.degrees(run.imu[:, 0]), color="0.75", lw=0.5,
                label="whole run")
        report.limit_cycle_axes(pr, ph, limit_cycle_deg(run))
        pr.set_title(f"{m}: torso pitch versus roll")
        pr.set(xlabel="pitch (deg)", ylabel="roll (deg)")
        pr.legend(fontsize=8)
    fig.suptitle("Whole-body stability of each robot: torso limit cycles (cf. paper Fig 9)")
    fig.tight_layout()
    return report._save(fig, path)
