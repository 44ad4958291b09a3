"""The coupled 4-cell network (Fig 2, eq 4–6): each gait preset locks to its phase pattern from
random starts, with four equal amplitudes; the same with the eq 7 feedback on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crawld.core import gaits, phase
from crawld.config import CpgConfig, FeedbackConfig
from crawld.core.cpg import Cpg, record
from crawld.core.gaits import LIMBS

# The network is specified at the paper-range reference cadence (0.6 Hz stance, 1.2 Hz swing);
# the robot's tuned default cadence is checked by the gait tests.
REF = {"omega_stance": 1.2 * np.pi, "omega_swing": 2.4 * np.pi}

NO_FEEDBACK = FeedbackConfig(fast=False, stop=False)


def run_from_random_start(cfg: CpgConfig, fb: FeedbackConfig, seed: int, seconds: float):
    rng = np.random.default_rng(seed)
    net = Cpg(cfg, fb, x0=rng.uniform(-1, 1, 4), y0=rng.uniform(-1, 1, 4))
    return record(net, seconds, every=0.002)


def lock_error(cfg: CpgConfig, fb: FeedbackConfig, seed: int, seconds: float) -> float:
    """Largest deviation from cfg.gait's lags over every LArm cycle after the third."""
    t, _, y = run_from_random_start(cfg, fb, seed, seconds)
    t_cycle = phase.period(t, y[:, 0], since=t[-1] / 2)
    lags = phase.cycle_lags(t, y, since=3 * t_cycle)
    assert lags.shape[0] >= 2, "too few cycles recorded"
    expected = list(gaits.expected_lags(cfg.gait).values())
    return max(phase.circular_diff(v, e) for row in lags for v, e in zip(row, expected))


def test_crawl_locks_to_fig2_pattern_within_5_deg_after_3_cycles_from_50_starts():
    cfg = CpgConfig(**REF, gait="crawl")
    assert gaits.expected_lags("crawl") == {"RArm": 180.0, "LLeg": 180.0, "RLeg": 0.0}
    errors = [lock_error(cfg, NO_FEEDBACK, seed, 7.5) for seed in range(50)]
    assert max(errors) <= 5.0, f"worst start {int(np.argmax(errors))}: {max(errors):.2f}°"


@pytest.mark.parametrize("gait", ["trot", "pace", "bound", "walk"])
def test_each_other_preset_locks_to_its_own_pattern_after_3_cycles(gait):
    cfg = CpgConfig(**REF, gait=gait)
    errors = [lock_error(cfg, NO_FEEDBACK, 100 + seed, 7.5) for seed in range(15)]
    assert max(errors) <= 5.0, f"{gait}: worst {max(errors):.2f}°"


@pytest.mark.parametrize("gait", gaits.NAMES)
def test_coupled_amplitudes_of_the_four_cells_are_equal(gait):
    t, x, y = run_from_random_start(CpgConfig(**REF, gait=gait), NO_FEEDBACK, 7, 20.0)
    last = t > 15.0
    x_amp = x[last].max(axis=0) - x[last].min(axis=0)
    y_amp = y[last].max(axis=0) - y[last].min(axis=0)
    np.testing.assert_allclose(x_amp, x_amp.mean(), rtol=1e-3)
    np.testing.assert_allclose(y_amp, y_amp.mean(), rtol=1e-3)
    assert x_amp.mean() > 1.5  # a real stroke, not a collapsed network


def test_crawl_with_fast_and_stop_feedback_still_locks_to_the_crawl_pattern():
    fb = FeedbackConfig(F=50.0)  # the paper's F, fast and stop transitions on
    assert fb.fast and fb.stop
    errors = [lock_error(CpgConfig(**REF), fb, 200 + seed, 14.0) for seed in range(20)]
    assert max(errors) <= 5.0, f"worst {max(errors):.2f}°"


def test_coupling_presets_match_fig2_signs_and_have_zero_diagonal():
    kx, ky = gaits.coupling("crawl", 1.0)
    la, ra, ll, rl = (LIMBS.index(n) for n in ("LArm", "RArm", "LLeg", "RLeg"))
    assert not kx.any()  # 0/180° lags need no x terms: the paper's k_ij y_j exactly
    for i, j in [(la, rl), (ra, ll)]:  # diagonals: additive (in phase)
        assert ky[i, j] == ky[j, i] == 1.0
    for i, j in [(la, ra), (ll, rl), (la, ll), (ra, rl)]:  # opposite, ipsilateral: inhibitory
        assert ky[i, j] == ky[j, i] == -1.0
    for name in gaits.NAMES:
        kx, ky = gaits.coupling(name, 2.0)
        assert not np.diag(kx).any() and not np.diag(ky).any()
        np.testing.assert_allclose(np.hypot(kx, ky) + 2.0 * np.eye(4), 2.0)  # |k_ij| = k
    kx, _ = gaits.coupling("walk", 1.0)
    assert np.count_nonzero(kx) == 8  # the quarter-period pairs


def test_unknown_gait_is_refused_with_the_allowed_names():
    with pytest.raises(ValueError, match=r"gait = 'gallop'.*crawl, trot, pace, bound, walk"):
        gaits.coupling("gallop", 1.0)
    with pytest.raises(ValueError, match=r"cpg.k"):
        gaits.coupling("crawl", math.nan)
