"""Sensory feedback of eq 7: the fast transition speeds the start of swing, the stop transition
holds a limb while its left/right counterpart swings, x̂ may come from the joint sensors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crawld.core import phase
from crawld.config import CpgConfig, FeedbackConfig
from crawld.core.cpg import Cpg, record
from crawld.core.gaits import LIMBS

PI = math.pi
LARM, RARM = LIMBS.index("LArm"), LIMBS.index("RArm")


def swing_start_durations(fb: FeedbackConfig) -> np.ndarray:
    """Single uncoupled cells: time from each swing onset (y ↓ 0 at x ≈ −1, limb furthest
    back) until x is back at 0 — the part of the stance→swing switch eq 7's F acts on."""
    net = Cpg(CpgConfig(k=0.0), fb, x0=np.ones(4), y0=np.zeros(4))
    t, x, y = record(net, 12.0)
    onsets = phase.swing_onsets(t, y[:, 0])
    x_up = phase.stance_onsets(t, x[:, 0])  # x crossing 0 upward
    return np.array([x_up[x_up > o][0] - o for o in onsets if o > 5.0 and (x_up > o).any()])


def test_fast_transition_shortens_the_start_of_swing_tenfold():
    without = swing_start_durations(FeedbackConfig(fast=False, stop=False))
    with_fast = swing_start_durations(FeedbackConfig(fast=True, stop=False, F=50.0))
    quarter_swing = 0.5 * PI / CpgConfig().omega_swing  # 0.208 s on the plain limit cycle
    assert without.size >= 3 and with_fast.size >= 3
    np.testing.assert_allclose(without, quarter_swing, rtol=0.02)
    assert with_fast.max() < 0.1 * without.min(), (with_fast, without)  # measured: 19 vs 209 ms


def test_fast_transition_does_nothing_in_stance():
    fb = FeedbackConfig(fast=True, stop=False, F=50.0)
    # x < 0 but y > 0: late stance, the limb pushing back. F must not fire there.
    a = Cpg(CpgConfig(k=0.0), fb, x0=[-0.6] * 4, y0=[0.8] * 4)
    b = Cpg(CpgConfig(k=0.0), FeedbackConfig(fast=False, stop=False), x0=[-0.6] * 4, y0=[0.8] * 4)
    a.advance(0.05)
    b.advance(0.05)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.y, b.y)


@pytest.mark.parametrize("stop_x", [True, False])
def test_stop_transition_holds_limb_while_opposite_swings(stop_x):
    fb = FeedbackConfig(fast=False, stop=True, stop_x=stop_x)
    rng = np.random.default_rng(3)
    net = Cpg(CpgConfig(), fb, x0=rng.uniform(-1, 1, 4), y0=rng.uniform(-1, 1, 4))
    net.advance(6.0)
    t, x, y = record(net, 6.0)  # one sample per integration step
    # Gate of each step (state at its start): LArm in stance while RArm swings.
    held = (y[:-1, LARM] >= 0) & (y[:-1, RARM] < 0)
    dy = np.abs(np.diff(y[:, LARM]))
    dx = np.abs(np.diff(x[:, LARM]))
    assert held.sum() * 1e-3 > 1.0  # over a second of holds in 6 s
    assert dy[held].max() == 0.0  # ẏ = 0 exactly while RArm swings
    assert dy[~held].mean() > 1e-3  # and y moves otherwise
    if stop_x:
        assert dx[held].max() == 0.0  # the supporting limb stops in pitch too
    else:
        assert dx[held].mean() > 1e-3  # eq 7 as printed: x runs on
    # Each hold lasts as long as RArm's swing: it ends when RArm lands.
    on = phase.swing_onsets(t, y[:, RARM])
    land = phase.stance_onsets(t, y[:, RARM])
    swing_time = np.median([land[land > o][0] - o for o in on[:-1]])
    edges = np.flatnonzero(np.diff(held.astype(int)))
    runs = np.diff(edges)[held[edges[:-1] + 1]] * 1e-3
    np.testing.assert_allclose(runs, swing_time, atol=0.003)


def test_without_stop_transition_the_limb_moves_while_opposite_swings():
    net = Cpg(CpgConfig(), FeedbackConfig(fast=False, stop=False), x0=[1, -1, -1, 1],
              y0=[0.1, -0.1, -0.1, 0.1])
    net.advance(6.0)
    t, x, y = record(net, 3.0)
    window = (y[:-1, LARM] >= 0) & (y[:-1, RARM] < 0)
    assert np.abs(np.diff(y[:, LARM]))[window].min() > 0


def test_all_four_limbs_starting_in_swing_do_not_deadlock():
    """Gating the stop on the cell's own stance: nobody holds while in swing."""
    fb = FeedbackConfig(fast=True, stop=True, F=50.0)
    net = Cpg(CpgConfig(), fb, x0=[-0.5, -0.2, 0.3, 0.6], y0=[-0.8, -0.9, -0.7, -0.6])
    t, x, y = record(net, 10.0)
    for i in range(4):
        assert phase.swing_onsets(t, y[:, i]).size >= 4  # still cycling, every limb


def test_fast_transition_gate_uses_measured_x_when_given():
    """Four cells in early swing, own x < 0. The sensor says cells 0 and 2 are already forward
    (x̂ > 0): no F for them. For 1 and 3 it says still behind (x̂ < 0), held over the period:
    F stays on even after their own x has passed 0, unlike the open-loop gate."""
    cfg = CpgConfig(k=0.0)
    start = dict(x0=[-0.7] * 4, y0=[-0.7] * 4)
    fed = Cpg(cfg, FeedbackConfig(fast=True, stop=False, F=50.0), **start)
    plain = Cpg(cfg, FeedbackConfig(fast=False, stop=False), **start)
    open_loop = Cpg(cfg, FeedbackConfig(fast=True, stop=False, F=50.0), **start)
    x_hat = np.array([0.4, -0.4, 0.4, -0.4])
    for net in (fed, plain, open_loop):
        net.advance(0.03, x_measured=x_hat if net is fed else None)
    np.testing.assert_array_equal(fed.x[[0, 2]], plain.x[[0, 2]])
    assert (open_loop.x > plain.x).all()  # open loop: F until own x reached 0
    assert (fed.x[[1, 3]] - plain.x[[1, 3]] > 0.5 * 50 * 0.03).all()  # F the whole 30 ms
    assert (fed.x[[1, 3]] > open_loop.x[[1, 3]] + 0.5).all()


def test_non_finite_measured_x_is_refused_and_leaves_the_state_alone():
    net = Cpg(CpgConfig(), FeedbackConfig(), rng=np.random.default_rng(0))
    before = net.copy_state()
    with pytest.raises(ValueError, match="x_measured"):
        net.advance(0.01, x_measured=np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="x_measured"):
        net.advance(0.01, x_measured=np.zeros(3))
    np.testing.assert_array_equal(net.x, before[0])
    np.testing.assert_array_equal(net.y, before[1])
