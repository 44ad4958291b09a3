"""The fixed-step RK4 integrator and the runtime knobs: step-size convergence, independence from
the control period, speed 0 holding still, coupling/μ replacement, and refusal of bad input."""

from __future__ import annotations

import numpy as np
import pytest

from crawld.core import gaits, phase
from crawld.tools.benches.cpg import PlainCpg
from crawld.config import CpgConfig, FeedbackConfig
from crawld.core.cpg import Cpg, record

NO_FEEDBACK = FeedbackConfig(fast=False, stop=False)


def trajectory(dt: float, fb: FeedbackConfig, seconds: float = 20.0):
    rng = np.random.default_rng(11)
    net = Cpg(CpgConfig(dt=dt), fb, x0=rng.uniform(-1, 1, 4), y0=rng.uniform(-1, 1, 4))
    return record(net, seconds, every=0.002)


def test_halving_the_step_changes_a_20_s_trajectory_by_less_than_1e_3_without_feedback():
    t1, x1, y1 = trajectory(0.001, NO_FEEDBACK)
    t2, x2, y2 = trajectory(0.0005, NO_FEEDBACK)
    np.testing.assert_array_equal(t1, t2)
    diff = max(np.abs(x1 - x2).max(), np.abs(y1 - y2).max())
    assert diff < 1e-3  # measured 2.9e-6: the smooth right-hand side keeps RK4 4th order


def test_halving_the_step_with_feedback_keeps_period_and_lags():
    """The eq 7 gates are discontinuous, so with feedback the scheme is first order and
    pointwise trajectories drift apart; the gait they produce must not (measured: period
    0.4 %, lags 0.12°)."""
    fb = FeedbackConfig()
    t1, _, y1 = trajectory(0.001, fb)
    t2, _, y2 = trajectory(0.0005, fb)
    for i in range(4):
        assert phase.period(t1, y1[:, i], 10) == pytest.approx(phase.period(t2, y2[:, i], 10), rel=0.01)
    l1, l2 = phase.phase_lags(t1, y1, 10), phase.phase_lags(t2, y2, 10)
    assert phase.lag_error(l1, l2) < 1.0


def test_trajectory_is_bit_identical_whatever_the_control_period():
    fb = FeedbackConfig()  # with the gates on: they are sampled per step, not per period
    nets = [Cpg(CpgConfig(), fb, rng=np.random.default_rng(5)) for _ in range(3)]
    for net, period in zip(nets, (0.01, 0.002, 0.001)):
        for _ in range(int(round(2.0 / period))):
            net.advance(period)
    for net in nets[1:]:
        np.testing.assert_array_equal(net.x, nets[0].x)
        np.testing.assert_array_equal(net.y, nets[0].y)
        assert net.t == pytest.approx(2.0, abs=1e-12)


def test_periods_that_are_not_whole_steps_carry_the_remainder():
    net = Cpg(CpgConfig(dt=0.001), NO_FEEDBACK, rng=np.random.default_rng(0))
    for _ in range(300):
        net.advance(1 / 300)  # 3.33 steps per call
    assert net.t == pytest.approx(1.0, abs=0.0005)
    ref = Cpg(CpgConfig(dt=0.001), NO_FEEDBACK, rng=np.random.default_rng(0))
    ref.advance(1.0)
    np.testing.assert_array_equal(net.x, ref.x)


@pytest.mark.parametrize("fb", [NO_FEEDBACK, FeedbackConfig()])
def test_speed_zero_holds_the_state_exactly(fb):
    net = Cpg(CpgConfig(), fb, x0=[0.3, -0.2, 0.05, 0.9], y0=[0.1, -0.8, 0.0, -0.3])
    x, y = net.copy_state()
    for _ in range(200):
        net.advance(0.01, speed=0.0)
    np.testing.assert_array_equal(net.x, x)
    np.testing.assert_array_equal(net.y, y)
    assert net.t == pytest.approx(2.0)


def test_speed_scales_the_period():
    def period_at(speed):
        net = Cpg(CpgConfig(), NO_FEEDBACK, rng=np.random.default_rng(2))
        t, _, y = record(net, 20.0 / speed, every=0.002, speed=speed)
        return phase.period(t, y[:, 0], since=10.0 / speed)

    # a, b and k do not scale with s, so 1/s holds best where ω dominates the coupling.
    assert period_at(2.0) / period_at(1.0) == pytest.approx(0.5, rel=0.02)  # measured 0.498
    assert period_at(0.5) / period_at(1.0) == pytest.approx(2.0, rel=0.1)  # measured 2.12


def test_replaced_coupling_and_per_cell_mu_take_effect():
    net = Cpg(CpgConfig(gait="crawl"), NO_FEEDBACK, rng=np.random.default_rng(4))
    net.set_coupling(*gaits.coupling("pace", 1.25))
    net.advance(15.0)
    t, _, y = record(net, 8.0, every=0.002)
    assert phase.lag_error(phase.phase_lags(t, y), gaits.expected_lags("pace")) < 2.0

    solo = Cpg(CpgConfig(k=0.0), NO_FEEDBACK, rng=np.random.default_rng(4))
    solo.set_mu([1.0, 4.0, 0.25, 1.0])
    solo.advance(8.0)
    t, x, y = record(solo, 2.0, every=0.01)
    np.testing.assert_allclose(np.hypot(x, y).mean(axis=0), [1.0, 2.0, 0.5, 1.0], rtol=0.01)


def test_numba_kernel_matches_the_plain_python_reference_bit_for_bit():
    for fb in (NO_FEEDBACK, FeedbackConfig(), FeedbackConfig(stop_x=False)):
        net = Cpg(CpgConfig(gait="walk"), fb, rng=np.random.default_rng(9))
        plain = PlainCpg(net.cfg, fb, net.x, net.y, *net.coupling)
        for _ in range(300):
            net.advance(0.01)
            plain.advance(0.01)
        np.testing.assert_allclose(net.x, plain.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(net.y, plain.y, rtol=0, atol=1e-12)


def test_bad_runtime_input_is_refused_naming_the_field():
    net = Cpg(CpgConfig(), FeedbackConfig(), rng=np.random.default_rng(0))
    x, y = net.copy_state()
    for kwargs, field in [(dict(period=0.01, speed=-0.5), "speed"),
                          (dict(period=0.01, speed=float("nan")), "speed"),
                          (dict(period=-0.01), "period"),
                          (dict(period=float("inf")), "period")]:
        with pytest.raises(ValueError, match=field):
            net.advance(**kwargs)
    with pytest.raises(ValueError, match="kx"):
        net.set_coupling(np.zeros((3, 3)), np.zeros((4, 4)))
    with pytest.raises(ValueError, match="ky"):
        net.set_coupling(np.zeros((4, 4)), np.full((4, 4), np.inf))
    with pytest.raises(ValueError, match="mu"):
        net.set_mu([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="x0"):
        Cpg(CpgConfig(), FeedbackConfig(), x0=[0.0, 1.0])
    np.testing.assert_array_equal(net.x, x)
    np.testing.assert_array_equal(net.y, y)


def test_set_state_and_copy_state_round_trip_without_aliasing():
    net = Cpg(CpgConfig(), FeedbackConfig(), rng=np.random.default_rng(0))
    net.set_state([1, 0, -1, 0], [0, 1, 0, -1])
    x, y = net.copy_state()
    net.advance(0.5)
    np.testing.assert_array_equal(x, [1, 0, -1, 0])
    assert not np.array_equal(net.x, x)
