"""crawld.core.phase on signals with known timing: swing onsets, period, duty factor, lags."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crawld.core import phase


def square_gait(t, period, duty, delays):
    """y > 0 for the first `duty` of each cycle after each limb's delay (stance first), so the
    swing onset of limb i is at delays[i] + duty·period (mod period)."""
    cols = []
    for d in delays:
        u = ((t - d) / period) % 1.0
        cols.append(np.where(u < duty, 1.0, -1.0) * (0.5 + 0.5 * np.cos(2 * np.pi * u) ** 2))
    return np.stack(cols, axis=1)


def test_swing_onsets_are_downward_zero_crossings_interpolated():
    t = np.linspace(0, 10, 1001)
    y = np.sin(2 * np.pi * 0.5 * t)  # crosses 0 downward at t = 1, 3, 5, 7, 9
    np.testing.assert_allclose(phase.swing_onsets(t, y), [1, 3, 5, 7, 9], atol=1e-4)
    assert phase.period(t, y) == pytest.approx(2.0, abs=1e-4)
    assert phase.duty_factor(t, y) == pytest.approx(0.5, abs=1e-3)


def test_duty_factor_and_lags_of_a_known_four_limb_pattern():
    t = np.arange(0, 20, 0.001)
    y = square_gait(t, 1.6, 0.75, delays=[0.0, 0.8, 0.4, 1.2])  # RArm ½, LLeg ¼, RLeg ¾ late
    assert phase.period(t, y[:, 0]) == pytest.approx(1.6, abs=1e-3)
    assert phase.duty_factor(t, y[:, 2]) == pytest.approx(0.75, abs=1e-3)
    lags = phase.phase_lags(t, y, since=2.0)
    expected = {"RArm": 180.0, "LLeg": 90.0, "RLeg": 270.0}
    assert phase.lag_error(lags, expected) < 0.5
    assert phase.cycle_lags(t, y, since=2.0).shape[1] == 3


def test_lags_near_zero_average_on_the_circle():
    t = np.arange(0, 20, 0.001)
    y = square_gait(t, 1.0, 0.6, delays=[0.0, 0.5, 0.5, 0.0])
    y[:, 3] = square_gait(t + 0.003 * np.sign(np.sin(7 * t)), 1.0, 0.6, [0.0])[:, 0]  # ±1°
    lags = phase.phase_lags(t, y)
    assert phase.circular_diff(lags["RLeg"], 0.0) < 1.5  # not ~180 from averaging 1° and 359°
    assert 0.0 <= lags["RLeg"] < 360.0


def test_a_lag_just_under_a_full_cycle_rounds_to_0_not_360():
    assert phase.round_lag(359.96, 1) == 0.0
    assert phase.round_lag(359.94, 1) == 359.9
    assert phase.round_lag(180.04, 1) == 180.0
    assert math.isnan(phase.round_lag(math.nan, 2))


def test_too_short_records_give_nan_not_an_error():
    t = np.linspace(0, 1, 101)
    y = np.ones((101, 4))
    assert math.isnan(phase.period(t, y[:, 0]))
    assert math.isnan(phase.duty_factor(t, y[:, 0]))
    assert all(math.isnan(v) for v in phase.phase_lags(t, y).values())
    assert math.isnan(phase.lag_error(phase.phase_lags(t, y), {"RArm": 180.0}))


def test_mismatched_arrays_are_refused():
    with pytest.raises(ValueError, match="t and y"):
        phase.swing_onsets(np.zeros(5), np.zeros(4))
    with pytest.raises(ValueError, match="y: allowed"):
        phase.phase_lags(np.zeros(5), np.zeros((5, 3)))
