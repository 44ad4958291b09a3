"""The estimator's compiled sample step (crawld.core.heading._sample) computes what the readable
heading_step and window_mean define. The window mean is bit for bit (the kernel sums as NumPy's
pairwise add.reduce does); the heading step agrees to 1e-12 rad, not bit for bit, because the
NumPy version's norm and 3×3 products go through BLAS, which orders (and fuses) its sums its
own way."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from crawld.core import heading
from crawld.config import ImuConfig

angles = st.floats(-math.pi, math.pi)
rates = st.floats(-20.0, 20.0)  # rad/s: far beyond a crawl's, and small ones too
tiny = st.floats(-1e-13, 1e-13)  # rotation vectors below _exp's 1e-12 threshold


@settings(max_examples=500, deadline=None)
@given(st.floats(-50.0, 50.0), angles, st.floats(-1.5, 1.5),
       st.one_of(st.tuples(rates, rates, rates), st.tuples(tiny, tiny, tiny)),
       st.floats(0.001, 0.05))
def test_compiled_heading_step_matches_the_readable_one_to_1e_12_rad(h, roll, pitch, g, dt):
    gyro = np.array(g)
    ref = heading.heading_step(h, np.array([roll, pitch, 0.0]), gyro, dt)
    got = heading._heading_step(h, roll, pitch, *(gyro * dt))
    assert abs(got - ref) <= 1e-12 * max(1.0, abs(h))


@settings(max_examples=300, deadline=None)
@given(st.integers(2, 700).flatmap(lambda m: st.tuples(
    st.lists(st.floats(-1e3, 1e3), min_size=m, max_size=m), st.integers(0, m - 1),
    st.integers(1, m))))
def test_compiled_window_mean_is_numpys_mean_bit_for_bit(case):
    values, i, n = case
    ring = np.array(values)
    got = heading._window_mean(ring, i, n, np.zeros(len(ring)),
                                np.zeros((heading.STACK, 3), np.int64), np.zeros(heading.STACK))
    assert np.float64(got).view(np.int64) == np.float64(heading.window_mean(ring, i, n)).view(
        np.int64)


def test_estimator_follows_the_readable_definitions_over_a_crawl_like_minute():
    """6000 samples of a yawing, rolling, pitching torso with a changing window: heading within
    1e-9 rad of heading_step integrated alone, means as window_mean over those headings."""
    dt, rng = 0.01, np.random.default_rng(3)
    est = heading.HeadingEstimator(ImuConfig(), dt)
    h_ref, prev, ring, i, filled = 0.0, None, np.zeros(len(est._ring)), 0, 0
    for k in range(6000):
        t = k * dt
        angle = np.array([0.1 * math.sin(3 * t), 1.0 + 0.05 * math.cos(5 * t), 0.0])
        gyro = np.array([0.3 * math.cos(3 * t), -0.2, 0.1 * math.sin(1.3 * t)]) + rng.normal(
            0, 0.01, 3)
        window = 1.0 + (k // 500) % 4  # s: the cycle estimate moves
        est.update(gyro, angle, False, window)
        h_ref = heading.heading_step(h_ref, angle if prev is None else prev, gyro, dt)
        prev = angle
        i, filled = (i + 1) % len(ring), min(filled + 1, len(ring))
        ring[i] = h_ref
        n = max(1, min(int(round(window / dt)), filled - 1))
        assert abs(est.heading - h_ref) < 1e-9
        assert abs(est.heading_mean - heading.window_mean(ring, i, n)) < 1e-9
        assert est.window_s == n * dt
