"""A single modified Hopf cell (eq 1–3 / 4–6 without coupling or feedback): amplitude, period,
stance fraction, the eq 6 frequency switch, and numerical safety of the steep sigmoid."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from crawld.core import phase
from crawld.tools.benches.cpg import PlainCpg
from crawld.config import CpgConfig, FeedbackConfig
from crawld.core.cpg import Cpg, derivatives, record

NO_FEEDBACK = FeedbackConfig(fast=False, stop=False)
PI = math.pi


def uncoupled(**kw) -> CpgConfig:
    """Four independent cells: k = 0 makes the network four single-cell experiments at once."""
    return CpgConfig(k=0.0, **kw)


@pytest.mark.parametrize("mu", [1.0, 2.25])
def test_cell_reaches_amplitude_sqrt_mu_within_2_percent_in_5_s_from_50_starts(mu):
    rng = np.random.default_rng(42)
    cfg = uncoupled(mu=mu)
    period = PI / cfg.omega_stance + PI / cfg.omega_swing
    worst = 0.0
    for _ in range(13):  # 13 runs × 4 cells ≥ 50 starts, from near the origin to r ≈ 2.8
        x0 = rng.uniform(-2, 2, 4) * rng.choice([0.01, 1.0], 4)
        y0 = rng.uniform(-2, 2, 4) * rng.choice([0.01, 1.0], 4)
        net = Cpg(cfg, NO_FEEDBACK, x0=x0, y0=y0)
        net.advance(5.0)
        t, x, y = record(net, period, every=0.01)  # one full cycle from t = 5 s on
        r = np.hypot(x, y)
        worst = max(worst, float(np.abs(r / math.sqrt(mu) - 1).max()))
    assert worst < 0.02, f"amplitude off √μ by {worst:.2%} after 5 s"


# (ω_stance, ω_swing) rad/s from the paper's "ω ≈ 1, the arm cannot swing" to its 24π limit,
# through the crawld default and the stable [2, 10]·2π band; one with equal frequencies.
PAIRS = [(1.0, 2.0), (1.2 * PI, 2.4 * PI), (4 * PI, 4 * PI), (4 * PI, 10 * PI),
         (10 * PI, 20 * PI), (12 * PI, 24 * PI)]


@pytest.mark.parametrize("w_stance,w_swing", PAIRS)
def test_cell_period_and_stance_fraction_follow_the_two_omegas(w_stance, w_swing):
    cfg = uncoupled(omega_stance=w_stance, omega_swing=w_swing)
    expected_t = PI / w_stance + PI / w_swing
    expected_duty = w_swing / (w_stance + w_swing)
    net = Cpg(cfg, NO_FEEDBACK, x0=[1.0, 0.3, -0.5, 0.0], y0=[0.0, 0.8, -0.5, -1.2])
    net.advance(5.0)  # onto the limit cycle
    t, x, y = record(net, 5 * expected_t)
    for i in range(4):
        assert phase.period(t, y[:, i]) == pytest.approx(expected_t, rel=0.03)
        assert abs(phase.duty_factor(t, y[:, i]) - expected_duty) < 0.03


def test_eq6_frequency_is_omega_stance_for_positive_y_and_omega_swing_for_negative_y():
    cfg = uncoupled(omega_stance=2.0, omega_swing=7.0)
    k0 = np.zeros((4, 4))
    dx, dy = np.empty(4), np.empty(4)
    theta = np.array([0.5, 2.0, -0.5, -2.5])  # two in stance (y > 0), two in swing
    x, y = np.cos(theta), np.sin(theta)  # on the unit circle: ẋ = −ω y exactly
    derivatives(x, y, cfg.a, cfg.b, cfg.c, np.ones(4), 2.0, 7.0, k0, k0, np.zeros(4),
                np.zeros(4, dtype=bool), False, dx, dy)
    omega = -dx / y
    np.testing.assert_allclose(omega, [2.0, 2.0, 7.0, 7.0], rtol=1e-12)
    np.testing.assert_allclose(dy / x, omega, rtol=1e-12)  # ẏ = +ω x (eq 5's sign)


def test_tanh_form_of_the_sigmoid_equals_eq6_where_the_exponential_is_safe():
    c = 3.0  # gentle slope: 1/(1+e^{∓cy}) is computable directly
    y = np.linspace(-2, 2, 41)
    x = np.sqrt(np.clip(1 - y**2, 0, None))
    k0 = np.zeros((4, 4))
    for chunk in np.array_split(np.arange(41), 11):
        yy = np.resize(y[chunk], 4)
        xx = np.resize(x[chunk], 4)
        dx, dy = np.empty(4), np.empty(4)
        derivatives(xx, yy, 2.0, 5.0, c, np.ones(4), 3.0, 9.0, k0, k0, np.zeros(4),
                    np.zeros(4, dtype=bool), False, dx, dy)
        omega = 3.0 / (1 + np.exp(-c * yy)) + 9.0 / (1 + np.exp(c * yy))  # eq 6 verbatim
        r2 = xx**2 + yy**2
        np.testing.assert_allclose(dx, 2.0 * (1 - r2) * xx - omega * yy, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("c", [100.0, 10000.0])
def test_steep_sigmoid_raises_no_overflow_warning(c):
    cfg = CpgConfig(c=c)
    fb = FeedbackConfig()
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        # Far off the cycle (|c·y| up to 10^5) and through many sign changes of y.
        net = Cpg(cfg, fb, x0=[0.1, -3.0, 2.0, 0.0], y0=[8.0, -9.0, 0.001, -0.001])
        t, x, y = record(net, 5.0, every=0.01)
        plain = PlainCpg(cfg, fb, [0.1, -3.0, 2.0, 0.0], [8.0, -9.0, 0.001, -0.001], *net.coupling)
        plain.advance(1.0)
        phase.phase_lags(t, y)
    assert np.isfinite(x).all() and np.isfinite(y).all()
    assert np.isfinite(plain.x).all() and np.isfinite(plain.y).all()
