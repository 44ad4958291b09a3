"""Knee lift on demand (crawld.core.grip): the IMU's pitch range per gait cycle tells a floor that
grips the swinging knee, and only there is the lift switched in."""

import pytest

from crawld.config import GripConfig
from crawld.core.grip import GripMonitor

from tests.test_gait_crawl import sims


def _cycles(monitor: GripMonitor, ranges, samples: int = 50) -> list[bool]:
    """Feed whole cycles of a triangle-wave pitch with these peak-to-peak ranges."""
    out = []
    for r in ranges:
        for k in range(samples):
            pitch = 1.0 + r * (1 - abs(2 * k / (samples - 1) - 1))  # 1.0 → 1.0 + r → 1.0
            monitor.update(pitch, k == 0)
        out.append(monitor.gripped)
    return out


def test_two_gripping_cycles_in_a_row_switch_the_lift_in_one_does_not():
    m = GripMonitor(GripConfig(pitch_range_rad=0.13, cycles=2))
    # the first onset only opens a cycle; a single high cycle between calm ones is not a floor
    assert _cycles(m, [0.3, 0.07, 0.2, 0.07, 0.2, 0.25]) == [False] * 6
    m.update(1.0, True)  # closes the 0.25 cycle: the second high one in a row
    assert m.gripped and m.last_range == pytest.approx(0.25, abs=0.01)
    assert _cycles(m, [0.05, 0.05]) == [True, True]  # it stays in for the crawl
    m.reset()
    assert not m.gripped and m.last_range is None


def test_auto_off_never_switches_the_lift_in():
    m = GripMonitor(GripConfig(auto=False))
    _cycles(m, [0.3] * 6)
    m.update(1.0, True)
    assert not m.gripped and m.last_range == pytest.approx(0.3, abs=0.01)


@pytest.mark.slow
@pytest.mark.parametrize("friction", [1.5, 2.0])
def test_a_grippy_floor_is_sensed_and_crawled_with_the_lift(friction, gripped):
    res = gripped[friction]
    assert res["knee_lift"] is True
    assert res["fell"] is False
    assert res["steady_speed_mps"] >= 0.08, res
    assert abs(res["heading_change_deg"]) <= 5.0, res


@pytest.fixture(scope="module")
def gripped():
    return sims({f: ("--seconds", "60", "--seed", "1", "--set", f"sim.friction={f}")
                 for f in (1.5, 2.0)})
