"""The closed steering loop on the PyBullet NAO, through real `crawld sim` processes: a turn
command is a yaw rate, tracked at cadences where the paper's open-loop hip roll turns the wrong
way; turn 0 holds the heading against a biased gyro; cmd/vel in SI units. The summary's heading
is the simulator's ground truth, which the controller never sees (it steers on the gyro)."""

from __future__ import annotations

import math

import pytest

from crawld.config import TurnConfig
from crawld.core.steering import max_rate_dps
from tests.test_gait_crawl import sim, sims

TRACK = {(1.3, -1.0), (0.6, 0.5), (0.3, -0.5)}  # 1.3: open-loop turn +1 went −91° in 30 s;
# 0.3: steered by the arm sweep alone (hip roll and stride do not turn the slow crawl)
CLOSED = ("--set", "turn.control=closed")


@pytest.fixture(scope="module")
def steered():
    runs = {("track", s, t): ("--seconds", "40", "--seed", "1", "--speed", str(s), "--turn", str(t),
                              *CLOSED) for s, t in TRACK}
    runs["bias"] = ("--seconds", "60", "--seed", "2", "--set", "sim.gyro_bias_dps=0.5", *CLOSED)
    runs["vel"] = ("--seconds", "60", "--seed", "1", "--vx", "0.10", "--wz", "0.03", *CLOSED)
    return sims(runs)


@pytest.mark.slow
@pytest.mark.parametrize("speed, turn", sorted(TRACK))
def test_turn_is_a_yaw_rate_tracked_within_25_percent(speed, turn, steered):
    res = steered["track", speed, turn]
    want = turn * max_rate_dps(TurnConfig(), speed)
    assert res["fell"] is False
    assert res["yaw_rate_cmd_dps"] == pytest.approx(want, abs=1e-3)
    assert res["yaw_rate_dps"] * want > 0, res  # never the wrong sense
    assert abs(res["yaw_rate_dps"] - want) <= max(0.25 * abs(want), 0.3), res
    assert res["steering_saturated"] is False, res


@pytest.mark.slow
def test_an_unreachable_set_point_ends_the_sim_summary_saturated():
    # 6 °/s at speed 0.4, twice what the actuators reach there (docs/gait.md,
    # Steering: the reach sweep); 20 s, of which the last 8+ are judged
    res = sim("--seconds", "20", "--seed", "1", "--speed", "0.4", "--turn", "1",
              "--set", "turn.max_rate_dps=6", *CLOSED)
    assert res["yaw_rate_cmd_dps"] == pytest.approx(6.0)
    assert res["steering_saturated"] is True, res
    # judged from the gyro (the window's rate) and the effort pinned at its bound
    assert res["yaw_rate_window_dps"] < 0.8 * 6.0 and res["steering_limit_frac"] > 0.5, res


@pytest.mark.slow
def test_heading_held_within_5_deg_with_a_half_degree_per_second_gyro_bias(steered):
    res = steered["bias"]
    assert res["fell"] is False
    # uncorrected, this bias reads ~0.9 °/s of yaw at the crawl's pitch: 55° in a minute
    assert abs(res["heading_change_deg"]) <= 5.0, res


@pytest.mark.slow
def test_vel_command_crawls_at_the_asked_speed_and_yaw_rate(steered):
    res = steered["vel"]
    assert res["fell"] is False and res["speed_cmd_mps"] == 0.10
    assert res["yaw_rate_cmd_dps"] == pytest.approx(math.degrees(0.03), abs=1e-3)
    # along the path: it turns ~100° in the minute, so along the initial heading is no speed
    assert res["path_speed_mps"] == pytest.approx(0.10, rel=0.15), res
    assert res["yaw_rate_dps"] == pytest.approx(math.degrees(0.03), rel=0.25), res
