"""The same controller and default config crawl the MuJoCo NAO too (`crawld sim --engine mujoco`,
real processes): the crawl is the controller's, not one engine's contact model. No per-engine
retune; the engines' settings are in docs/gait.md, "Two engines"."""

from __future__ import annotations

import pytest

from crawld.core import phase
from crawld.tools import sweep
from crawld.core.gaits import expected_lags
from tests.test_gait_crawl import sims

MJ = ("--engine", "mujoco", "--seed", "1")


@pytest.fixture(scope="module")
def mujoco_runs():
    return sims({"straight": (*MJ, "--seconds", "60"),
                 "slow": (*MJ, "--seconds", "30", "--speed", "0.5"),
                 "left": (*MJ, "--seconds", "30", "--turn", "1"),
                 "fast": (*MJ, "--seconds", "30", "--speed", "1.5")})


@pytest.mark.slow
def test_mujoco_nao_crawls_5_m_straight_in_the_crawls_phase_pattern(mujoco_runs):
    res = mujoco_runs["straight"]
    assert res["engine"] == "mujoco" and res["fell"] is False
    assert res["distance_m"] >= 5.0, res
    assert abs(res["heading_change_deg"]) <= 5.0, res  # the closed steering loop
    assert phase.lag_error(res["phase_lags_deg"], expected_lags("crawl")) <= 10.0, res


@pytest.mark.slow
def test_mujoco_speed_rises_with_the_speed_command(mujoco_runs):
    v = [mujoco_runs[k]["steady_speed_mps"] for k in ("slow", "straight", "fast")]
    assert v[0] < v[1] < v[2], v
    assert not any(mujoco_runs[k]["fell"] for k in ("slow", "fast"))


@pytest.mark.slow
def test_mujoco_turn_left_tracks_the_yaw_rate_set_point(mujoco_runs):
    res = mujoco_runs["left"]
    assert res["yaw_rate_cmd_dps"] > 0
    # the PyBullet acceptance's bar: within ±25 % of the set-point, the right sense, no fall
    assert sweep.tracked({**res, "turn_rate_dps": res["yaw_rate_dps"]}), res
