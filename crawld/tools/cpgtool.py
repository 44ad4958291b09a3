"""`crawld cpg`: the CPG network alone, open loop, so a parameter set can be seen before any robot
moves. Open loop means eq 7's x̂ is each cell's own x. Writes the trajectory as CSV, prints the
period, duty factor and phase lags measured over the second half of the run."""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from crawld.core import gaits, phase
from crawld.config import Config
from crawld.core.cpg import Cpg, record
from crawld.core.gaits import LIMBS

COLUMNS = ["t"] + [f"{v}_{limb}" for limb in LIMBS for v in ("x", "y")]
SEED = 0  # fixed start, so the same parameters always print the same figures


def _fail(msg: str) -> int:
    print(f"crawld cpg: {msg}", file=sys.stderr)
    return 1


def _json_safe(v):
    """NaN (no oscillation) as null, so the line stays valid JSON."""
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    return None if isinstance(v, float) and math.isnan(v) else v


def main(args, cfg: Config) -> int:
    seconds = args.seconds
    if not (math.isfinite(seconds) and 0 < seconds <= 3600):
        return _fail(f"--seconds = {seconds}: allowed: 0 < seconds <= 3600")
    gait = args.gait or cfg.cpg.gait
    if gait not in gaits.NAMES:
        return _fail(f"--gait = {gait!r}: allowed: {', '.join(gaits.NAMES)}")
    cpg_cfg = cfg.cpg.model_copy(update={"gait": gait})
    net = Cpg(cpg_cfg, cfg.feedback, rng=np.random.default_rng(SEED))
    t, x, y = record(net, seconds)

    since = seconds / 2
    periods = [phase.period(t, y[:, i], since) for i in range(len(LIMBS))]
    duties = [phase.duty_factor(t, y[:, i], since) for i in range(len(LIMBS))]
    lags = phase.phase_lags(t, y, since)
    expected = gaits.expected_lags(gait)
    summary = {
        "gait": gait,
        "seconds": seconds,
        "period_s": float(np.nanmedian(periods)) if not np.isnan(periods).all() else math.nan,
        "duty_factor": float(np.nanmean(duties)) if not np.isnan(duties).all() else math.nan,
        "phase_lags_deg": lags,
        "expected_lags_deg": expected,
        "lag_error_deg": phase.lag_error(lags, expected),
    }

    if args.out:
        data = np.empty((t.size, len(COLUMNS)))
        data[:, 0] = t
        data[:, 1::2] = x
        data[:, 2::2] = y
        try:
            np.savetxt(args.out, data, delimiter=",", header=",".join(COLUMNS), comments="",
                       fmt="%.9g")
        except OSError as e:
            return _fail(f"--out {args.out}: {e.strerror}")

    print(f"gait {gait}, {seconds:g} s open loop, figures over the second half")
    if math.isnan(summary["period_s"]):
        print("no oscillation: fewer than two swing onsets per limb (speed or ω too low for k?)")
    print(f"period {summary['period_s']:.4f} s "
          f"(π/ω_stance + π/ω_swing = {math.pi / cpg_cfg.omega_stance + math.pi / cpg_cfg.omega_swing:.4f} s)")
    print(f"duty factor {summary['duty_factor']:.3f} "
          f"(ω_swing/(ω_stance+ω_swing) = {cpg_cfg.omega_swing / (cpg_cfg.omega_stance + cpg_cfg.omega_swing):.3f})")
    for limb, v in lags.items():
        print(f"lag {limb} behind LArm {v:7.2f}°  (expected {expected[limb]:.0f}°)")
    if args.out:
        print(f"wrote {args.out} ({t.size} rows)")
    if args.json:
        print(json.dumps(_json_safe(summary)))
    return 0
