"""Whole-body limit cycle (Fig 9): a periodic attitude scores small, a non-repeating one large."""

from __future__ import annotations

import numpy as np
import pytest

from crawld.core.stability import limit_cycle, variation

RATE = 100.0


def periodic(seconds=40.0, f=0.8, noise=0.0, jitter=0.0, seed=0):
    """Pitch/roll on one orbit; jitter varies each cycle's length (phase runs unevenly)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, 1 / RATE)
    rate = 2 * np.pi * f * (1 + jitter * np.sin(2 * np.pi * 0.13 * t))
    ph = np.cumsum(rate) / RATE
    pitch = 30 + 3 * np.cos(ph) + 1.0 * np.cos(2 * ph) + noise * rng.standard_normal(t.size)
    roll = 2 * np.sin(ph) + noise * rng.standard_normal(t.size)
    onsets = np.interp(2 * np.pi * np.arange(1, int(ph[-1] / (2 * np.pi)) + 1), ph, t)
    return t, pitch, roll, onsets


def test_clean_periodic_attitude_is_one_cycle_repeated():
    t, pitch, roll, onsets = periodic()
    lc = limit_cycle(t, pitch, roll, onsets=onsets)
    assert lc["pitch_variation"] < 0.01 and lc["roll_variation"] < 0.01
    assert lc["pitch_cycles"].shape == lc["roll_cycles"].shape == (len(lc["bounds"]) - 1, 100)
    assert lc["period_s"] == pytest.approx(1 / 0.8, rel=1e-3)
    # the mean cycle is the orbit itself, starting at the onset (phase 0)
    ph = 2 * np.pi * lc["phase"]
    np.testing.assert_allclose(lc["roll_mean"], 2 * np.sin(ph), atol=0.01)
    np.testing.assert_allclose(lc["pitch_mean"], 30 + 3 * np.cos(ph) + np.cos(2 * ph), atol=0.01)


def test_noisy_but_periodic_attitude_scores_small():
    t, pitch, roll, onsets = periodic(noise=0.2)
    lc = limit_cycle(t, pitch, roll, onsets=onsets)
    # noise sd 0.2 against orbit amplitudes of ≈ 2.3 (pitch) and 1.4 (roll)
    assert 0.02 < lc["pitch_variation"] < 0.15
    assert 0.05 < lc["roll_variation"] < 0.2


def test_drifting_attitude_scores_large():
    rng = np.random.default_rng(1)
    t, pitch, roll, onsets = periodic()
    walk = np.cumsum(rng.standard_normal(t.size)) * 0.3  # slow random drift of the posture
    lc = limit_cycle(t, pitch + walk, roll + np.sin(0.37 * t) * 4 * np.sin(3.1 * t), onsets=onsets)
    assert lc["pitch_variation"] > 0.5
    assert lc["roll_variation"] > 0.5


def test_cutting_at_onsets_absorbs_uneven_cycle_lengths_a_fixed_period_does_not():
    t, pitch, roll, onsets = periodic(jitter=0.1)  # cycle lengths vary by up to ±10 %
    by_onsets = limit_cycle(t, pitch, roll, onsets=onsets)
    by_period = limit_cycle(t, pitch, roll, period=float(np.mean(np.diff(onsets))))
    assert by_onsets["roll_variation"] < 0.1  # what is left: the speed change within a cycle
    assert by_period["roll_variation"] > 5 * by_onsets["roll_variation"]


def test_transient_before_skip_is_left_out():
    t, pitch, roll, onsets = periodic()
    pitch = pitch + np.where(t < 8, 20 * np.exp(-t), 0)  # settling at the start
    assert limit_cycle(t, pitch, roll, onsets=onsets, skip_s=8)["pitch_variation"] < 0.01
    assert limit_cycle(t, pitch, roll, onsets=onsets, skip_s=0)["pitch_variation"] > 0.1
    assert limit_cycle(t, pitch, roll, onsets=onsets, skip_s=8)["bounds"][0] >= t[0] + 8


def test_variation_is_zero_for_identical_cycles_and_infinite_for_noise_around_a_flat_mean():
    assert variation(np.tile(np.sin(np.linspace(0, 6, 50)), (5, 1))) == pytest.approx(0, abs=1e-12)
    assert variation(np.array([[1.0, -1.0], [-1.0, 1.0]])) == float("inf")


@pytest.mark.parametrize("kw, match", [
    ({}, "exactly one"),
    ({"onsets": [1.0, 2.0], "period": 1.0}, "exactly one"),
    ({"period": 0.0}, "period"),
    ({"onsets": [3.0, 2.0, 5.0]}, "onsets"),
    ({"period": 1.0, "samples": 2}, "samples"),
    ({"period": 1.0, "skip_s": -1.0}, "skip_s"),
])
def test_bad_arguments_are_refused_naming_the_field(kw, match):
    t, pitch, roll, _ = periodic(seconds=20)
    with pytest.raises(ValueError, match=match):
        limit_cycle(t, pitch, roll, **kw)


def test_too_few_cycles_after_the_transient_is_an_error_not_a_guess():
    t, pitch, roll, onsets = periodic(seconds=12)
    with pytest.raises(ValueError, match="whole cycle"):
        limit_cycle(t, pitch, roll, onsets=onsets, skip_s=10)


def test_mismatched_or_unordered_samples_are_refused():
    t, pitch, roll, onsets = periodic(seconds=20)
    with pytest.raises(ValueError, match="pitch"):
        limit_cycle(t, pitch[:-1], roll, onsets=onsets)
    with pytest.raises(ValueError, match="t:"):
        limit_cycle(t[::-1], pitch, roll, onsets=onsets)
    with pytest.raises(ValueError, match="roll"):
        limit_cycle(t, pitch, np.where(t > 5, np.nan, roll), onsets=onsets)


def test_the_run_summary_scores_the_cycles_after_a_third_of_the_run_and_none_under_two():
    from crawld.telemetry.summary import limit_cycle_variation

    t, pitch, roll, _ = periodic(seconds=30.0, f=1.0)
    y0 = -np.sin(2 * np.pi * t)  # LArm's y: a swing (y < 0) starts every second
    got = limit_cycle_variation(t, pitch, roll, y0)
    assert 0 <= got["pitch_variation"] < 0.01 and 0 <= got["roll_variation"] < 0.01
    # cycles of opposite sign: a mean cycle near flat, so a large variation, not a small one
    flip = np.where(np.floor(t) % 2 == 0, 1.0, -1.0) * np.sin(2 * np.pi * t)
    assert limit_cycle_variation(t, flip, roll, y0)["pitch_variation"] > 10
    # a run of 4 s skips a third of it and has under two whole cycles left: no limit cycle
    short = t < 2.5
    assert limit_cycle_variation(t[short], pitch[short], roll[short], y0[short]) == {
        "pitch_variation": None, "roll_variation": None}
