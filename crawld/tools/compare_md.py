"""`crawld compare`'s summary.md: Table I, the gait figures side by side, speed against the
speed command, and the stop transition with feedback on against off (as docs/gait.md for NAO).
Pure text from the runs' numbers."""

from __future__ import annotations

import math
from pathlib import Path

from crawld.core import phase
from crawld.tools import dof

RULE = """Counting rule (crawld.tools.dof): the URDF's revolute and continuous joints, by name —
Head: the neck (eyes not counted); Arm: shoulder, elbow, wrist of one arm (hands and fingers not
counted); Torso: torso / waist joints; Leg: hip, knee, ankle of one leg. Arm and Leg are per limb
(the left one, checked equal to the right). NAO's HipYawPitch is one motor moving both hips, but
a joint in each leg of its model (LHipYawPitch, RHipYawPitch): it counts once in each leg, so
NAO's Leg is 6, as in the paper."""


def _f(v, nd: int = 3, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{nd}f}{unit}"


def _row(label: str, cells) -> str:
    return f"| {label} | " + " | ".join(cells) + " |"


def _head(first: str, names) -> list[str]:
    return [_row(first, names), "|---" * (len(names) + 1) + "|"]


def table1(tables: dict[str, dict]) -> list[str]:
    lines = ["## Table I: mechanical configuration (degrees of freedom)", "",
             dof.markdown(tables).rstrip(), ""]
    for m, tb in tables.items():
        paper = dof.PAPER.get(m)
        verdict = ("matches the paper's counts" if paper == tb["counts"] else
                   f"paper: {paper}" if paper else "(not in the paper)")
        extra = f"; not counted: {', '.join(tb['not_counted'])}" if tb["not_counted"] else ""
        lines.append(f"- {m}: {tb['counts']} — {verdict}{extra}")
    return lines + ["", RULE, ""]


def gait(runs, figs, seconds: float) -> list[str]:
    names = list(runs)
    s = {m: runs[m].summary for m in names}
    f = figs
    lines = [f"## Gait: the main runs ({seconds:g} s, `crawld sim`'s summary)", ""]
    lines += _head("quantity", names)
    rows = [
        ("steady speed (second half)", lambda m: _f(s[m]["steady_speed_mps"], 4, " m/s")),
        ("distance along initial heading", lambda m: _f(s[m]["distance_m"], 3, " m")),
        ("heading change", lambda m: _f(s[m]["heading_change_deg"], 1, "°")),
        ("period (median over cells, second half)", lambda m: _f(f[m]["period_s"], 3, " s")),
        ("duty factor (stance fraction)", lambda m: _f(f[m]["duty_factor"], 3)),
    ]
    for limb in ("RArm", "LLeg", "RLeg"):
        rows.append((f"phase lag {limb} behind LArm",
                     lambda m, limb=limb: _f(phase.round_lag(f[m]["phase_lags_deg"][limb], 1)
                                             if math.isfinite(f[m]["phase_lags_deg"][limb])
                                             else math.nan, 1, "°")))
    rows += [
        ("lag error (from the gait's lags)", lambda m: _f(f[m]["lag_error_deg"], 1, "°")),
        ("pitch / roll limit-cycle variation",
         lambda m: f"{_f(f[m]['pitch_variation'])} / {_f(f[m]['roll_variation'])}"),
        ("max roll", lambda m: _f(s[m]["max_roll_deg"], 1, "°")),
        ("fell", lambda m: str(s[m]["fell"]).lower()),
        ("real-time factor", lambda m: _f(s[m].get("realtime_factor"), 2, "×")),
    ]
    lines += [_row(label, [fn(m) for m in names]) for label, fn in rows]
    return lines + [""]


def speed_curve(figs, side_s: float) -> list[str]:
    names = list(figs)
    lines = [f"## Speed against the speed command ({side_s:g} s runs, steady speed m/s)", ""]
    lines += _head("`cmd/speed`", names)
    speeds = list(next(iter(figs.values()))["speed_curve"])
    for v in speeds:
        lines.append(_row(f"{v:g}", [_f(figs[m]["speed_curve"][v], 4) for m in names]))
    inc = []
    for m in names:
        c = [figs[m]["speed_curve"][v] for v in speeds]
        inc.append("yes" if all(a < b for a, b in zip(c, c[1:])) else "no")
    lines.append(_row("strictly increasing", inc))
    return lines + [""]


def stop_transition(sides, figs, side_s: float) -> list[str]:
    lines = [f"## Stop transition: eq 7's feedback on against off ({side_s:g} s, speed 1)", "",
             "| robot | stop transition | distance | steady speed | lag error | pitch / roll "
             "variation | held / stroke main-joint speed, measured (commanded) | fell |",
             "|---" * 8 + "|"]
    for m in figs:
        for key, label, run in (("stop_on", "on (default)", sides[m]["speeds"][1.0]),
                                ("stop_off", "off (`feedback.stop=false`)", sides[m]["stop_off"])):
            g, s = figs[m][key], run.summary
            lines.append(_row(m, [label, _f(s["distance_m"], 2, " m"),
                                  _f(s["steady_speed_mps"], 4, " m/s"),
                                  _f(g["lag_error_deg"], 1, "°"),
                                  f"{_f(g['pitch_variation'])} / {_f(g['roll_variation'])}",
                                  f"{_f(g['stop']['ratio'], 2)} ({_f(g['stop_commanded_ratio'], 2)})",
                                  str(s["fell"]).lower()]))
    lines += ["", "Held / stroke: the median speed of a limb's main (pitch) joint, measured, while "
              "its counterpart swings and it is held in stance, over that in the rest of its "
              "stance (crawld.core.stopping; median over the four limbs). ≈ 0: the supporting "
              "limb stops in pitch, as §II-C asks; ≈ 1: it keeps stroking. Per limb, measured "
              "held / stroke, °/s:", ""]
    for m in figs:
        st = figs[m]["stop_on"]["stop"]
        lines.append(f"- {m}, on: " + ", ".join(
            f"{limb} {_f(st['held_dps'][limb], 1)} / {_f(st['stroke_dps'][limb], 1)} °/s"
            for limb in st["held_dps"]))
    return lines + [""]


def summary(args, seconds: float, side_s: float, runs, sides, figs, tables,
            files: list[Path]) -> str:
    seed = next(iter(runs.values())).summary.get("seed")
    lines = [f"# crawld compare: {' vs '.join(runs)}", "",
             f"`crawld compare --models {','.join(runs)} --engine {args.engine} --seconds "
             f"{seconds:g}` (seed {seed}, lockstep). Every number and figure here is from these "
             "runs, each robot under the same core CPG with its own config defaults.", ""]
    lines += table1(tables)
    lines += gait(runs, figs, seconds)
    lines += speed_curve(figs, side_s)
    lines += stop_transition(sides, figs, side_s)
    lines += ["## Figures", ""]
    lines += [f"![{p.stem}]({p.name})" for p in files]
    return "\n".join(lines) + "\n"
