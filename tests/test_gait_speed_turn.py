"""Turning (§III-C2) through the real `crawld sim` process, 30 s each: the turn command turns
the NAO left or right (the speed command's test is in test_gait_crawl.py, beside the default
runs whose first 30 s are its speed 1)."""

from __future__ import annotations

import pytest

from tests.test_gait_crawl import SEEDS, sims


TURNS = (1.0, 0.5, -1.0)


@pytest.fixture(scope="module")
def all_turns():
    return sims({(seed, t): ("--seconds", "30", "--seed", str(seed), "--turn", str(t))
                 for seed in SEEDS for t in TURNS})


@pytest.fixture(params=SEEDS, ids=lambda s: f"seed{s}")
def turned(request, all_turns):
    """`crawld sim --json` after 30 s for each turn command, for one seed."""
    return {t: all_turns[request.param, t] for t in TURNS}


@pytest.mark.slow
def test_full_left_turns_at_least_30_deg_counter_clockwise(turned):
    assert turned[1.0]["fell"] is False
    assert turned[1.0]["heading_change_deg"] >= 30.0, turned[1.0]


@pytest.mark.slow
def test_full_right_turns_at_least_30_deg_clockwise(turned):
    assert turned[-1.0]["fell"] is False
    assert turned[-1.0]["heading_change_deg"] <= -30.0, turned[-1.0]


@pytest.mark.slow
def test_half_left_turns_left_less_than_full_left(turned):
    assert 0.0 < turned[0.5]["heading_change_deg"] < turned[1.0]["heading_change_deg"], turned
