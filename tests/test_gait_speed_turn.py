"""Speed (§III-C1) and turning (§III-C2) through the real `crawld sim` process, 30 s each:
the speed command makes the NAO crawl faster, the turn command turns it left or right."""

from __future__ import annotations

import pytest

from tests.test_gait_crawl import SEEDS, sims


SPEEDS, TURNS = (0.5, 1.0, 1.5), (1.0, 0.5, -1.0)


def _runs(option: str, values) -> dict:
    return {(seed, v): ("--seconds", "30", "--seed", str(seed), option, str(v))
            for seed in SEEDS for v in values}


@pytest.fixture(scope="module")
def sped():
    return sims(_runs("--speed", SPEEDS))


@pytest.fixture(scope="module")
def all_turns():
    return sims(_runs("--turn", TURNS))


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_a_higher_speed_command_crawls_faster_and_every_speed_forward(seed, sped):
    v = [sped[seed, s]["steady_speed_mps"] for s in SPEEDS]
    assert 0.0 < v[0] < v[1] < v[2], v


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
