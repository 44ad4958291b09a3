"""steering_saturated (crawld.core.saturation): the set-point not reached, judged from the gyro
heading and the loop's effort at its bound, never from the simulator's pose."""

from __future__ import annotations

import pytest

from crawld.config import TurnConfig
from crawld.core import saturation, steering

DT = 0.01


def _closed_loop(gain_dps: float, rate_cmd: float, seconds: float, cfg: TurnConfig | None = None):
    """The steering loop on a plant turning gain_dps per unit of hip-roll effort (and as much
    again per unit beyond, the stride), watched by the monitor as the controller does."""
    cfg = cfg or TurnConfig()
    st, mon, h = steering.Steering(cfg), saturation.SaturationMonitor(20.0), 0.0
    for _ in range(int(seconds / DT)):
        u = st.update(rate_cmd, h, 0.8, DT)
        mon.update(DT, True, rate_cmd, h, st.saturated)
        h += gain_dps * u * DT
    return st, mon


def test_steering_saturated_when_the_effort_is_held_at_its_bound_and_the_rate_falls_short():
    st, mon = _closed_loop(gain_dps=0.3, rate_cmd=2.0, seconds=40)  # reach 0.6 °/s: unreachable
    assert st.u == pytest.approx(st.u_max)  # pinned at the bound
    assert mon.saturated
    assert mon.rate_est_dps == pytest.approx(0.6, abs=0.05) and mon.limit_frac == 1.0


def test_steering_not_saturated_while_the_set_point_is_tracked():
    st, mon = _closed_loop(gain_dps=1.7, rate_cmd=2.0, seconds=40)
    assert not mon.saturated
    assert mon.rate_est_dps == pytest.approx(2.0, abs=0.05) and mon.limit_frac < 0.5


def test_steering_saturated_says_nothing_until_a_settled_window_then_starts_afresh_on_a_new_set_point():
    mon = saturation.SaturationMonitor(20.0, settle_s=4.0, min_s=8.0)
    for _ in range(int(11 / DT)):  # 11 s of a robot that does not turn at all, 2 °/s asked
        mon.update(DT, True, 2.0, 0.0, True)
    assert not mon.saturated and mon.rate_est_dps is None  # 7 s judged of the 8 needed
    for _ in range(int(2 / DT)):
        mon.update(DT, True, 2.0, 0.0, True)
    assert mon.saturated
    mon.update(DT, True, 1.0, 0.0, True)  # a new set-point
    assert not mon.saturated and mon.rate_est_dps is None
    mon.update(DT, False, 1.0, 0.0, False)  # not steering (stopped, ramping, open loop)
    assert not mon.saturated


@pytest.mark.parametrize("rate_cmd, est, frac, saturated", [
    (2.0, 1.65, 0.0, False),   # 17.5 % short: within the bar
    (2.0, 1.55, 0.0, True),    # 22.5 % short
    (-2.0, -1.9, 0.8, True),   # pinned and short
    (-2.0, -2.05, 0.8, False),  # pinned but there
    (0.665, 1.08, 0.4, True),  # over by 62 %: not held either (speed 0.35, seed 2)
    (2.0, 2.45, 0.0, False),   # over by 22.5 %: within the bar
    (-1.833, -2.344, 0.167, True),  # over by 28 % (speed 1.4, turn -1, seed 1: truth 28 % over)
    (0.95, 1.24, 0.0, False),  # over by 0.29 °/s: the slow cadences' spread, 0.3 °/s floor
    (0.5, 0.32, 0.0, False),   # slow set-point: 0.2 °/s floor
    (0.5, 0.28, 0.0, True),
    (0.5, -0.1, 0.0, True),    # the wrong way
    (0.0, 0.3, 0.6, True),     # cannot hold the heading: pinned
    (0.0, 0.3, 0.1, False),
])
def test_the_saturation_rule(rate_cmd, est, frac, saturated):
    assert saturation.judge(rate_cmd, est, frac) is saturated
