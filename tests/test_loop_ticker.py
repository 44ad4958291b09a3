"""The control loop's clock: absolute deadlines, skipped (never bunched) overruns, stats.
Behaviour only: no assertion depends on how promptly this box wakes a thread."""

import time

import numpy as np
import pytest

from crawld.daemon.loop import MAX_TICK_PERIODS, ExternalTicker, LoopStats, Ticker, robot_dt

SUMMARY_KEYS = {"rate_hz", "ticks", "overruns", "jitter_us", "compute_us", "parts_us"}
PCT_KEYS = {"p50", "p99", "max"}


def _burn_until(t_ns: int) -> None:
    while time.monotonic_ns() < t_ns:
        pass


def test_every_tick_wakes_at_or_after_its_deadline_on_the_absolute_grid():
    tk = Ticker(200.0, spin_us=300)
    tk.start()
    last = 0
    for _ in range(40):
        k = tk.wait()
        assert k > last  # indices only move forward
        assert tk.deadline_ns == tk.t0_ns + k * tk.period_ns  # t0 + k·period, no drift
        assert tk.wake_ns >= tk.deadline_ns
        last = k
    # Every grid slot up to the last is either a tick or a counted overrun.
    assert tk.ticks + tk.overruns == last == 40 + tk.overruns


def test_a_tick_lasting_three_and_a_half_periods_counts_three_overruns_and_resumes_on_grid():
    tk = Ticker(5.0, spin_us=300)  # 200 ms periods: the half period left is ample margin
    k0 = tk.wait()
    before = tk.overruns
    _burn_until(tk.t0_ns + k0 * tk.period_ns + 35 * tk.period_ns // 10)
    k1 = tk.wait()
    assert tk.overruns - before == 3
    assert k1 == k0 + 4
    assert tk.deadline_ns == tk.t0_ns + k1 * tk.period_ns
    assert tk.wake_ns >= tk.deadline_ns


def test_missed_deadlines_are_skipped_not_bunched():
    tk = Ticker(5.0, spin_us=300)
    start = time.monotonic_ns()
    tk.start(t0_ns=start - 25 * tk.period_ns // 10)  # 2.5 periods already gone
    k = tk.wait()
    assert (k, tk.overruns) == (3, 2)  # slots 1 and 2 skipped, slot 3 is in the future
    assert tk.wake_ns >= tk.t0_ns + 3 * tk.period_ns
    k_next = tk.wait()
    assert k_next == k + 1  # one slot later, not an immediate catch-up tick
    assert tk.wake_ns >= tk.t0_ns + k_next * tk.period_ns


def test_summary_has_exactly_the_design_fields_in_microseconds():
    st = LoopStats(100.0)
    for ns in (1_000, 2_000, 3_000, 100_000):
        st.record_jitter(ns)
    st.record_compute(15_000)
    st.ticks, st.overruns = 4, 1
    s = st.summary()
    assert set(s) == SUMMARY_KEYS
    assert set(s["jitter_us"]) == PCT_KEYS and set(s["compute_us"]) == PCT_KEYS
    assert (s["rate_hz"], s["ticks"], s["overruns"]) == (100.0, 4, 1)
    assert s["jitter_us"]["p50"] == 2.5
    assert s["jitter_us"]["max"] == 100.0
    assert 3.0 < s["jitter_us"]["p99"] <= 100.0
    assert s["compute_us"] == {"p50": 15.0, "p99": 15.0, "max": 15.0}


def test_stats_rings_keep_a_fixed_window_while_max_covers_the_whole_run():
    st = LoopStats(100.0, capacity=8)
    ring = st._jitter
    st.record_jitter(500_000)
    for _ in range(100):
        st.record_jitter(1_000)
    assert st._jitter is ring and ring.shape == (8,)  # preallocated, never grown
    s = st.summary()["jitter_us"]
    assert (s["p50"], s["p99"]) == (1.0, 1.0)  # the big one left the window
    assert s["max"] == 500.0


def test_empty_stats_report_none_rather_than_a_fake_zero():
    s = LoopStats(100.0).summary()
    assert s["jitter_us"] == {"p50": None, "p99": None, "max": None}
    assert s["ticks"] == 0 and s["parts_us"] is None


def test_tick_parts_report_each_part_over_a_fixed_window():
    from crawld.daemon.loop import PARTS, PARTS_CAPACITY
    st = LoopStats(100.0)
    st.record_parts(9_000_000, 9_000_000, 9_000_000, 9_000_000)  # leaves the window below
    for k in range(PARTS_CAPACITY):
        st.record_parts(40_000, 5_000 + k % 2, 30_000, 1_000)
    p = st.summary()["parts_us"]
    assert list(p) == list(PARTS) == ["update", "encode", "publish", "after"]
    assert p["update"] == {"p50": 40.0, "p99": 40.0} and p["publish"]["p99"] == 30.0
    assert p["encode"]["p50"] == 5.0 and p["after"]["p99"] == 1.0


def test_compute_marks_record_the_time_between_them():
    tk = Ticker(100.0)
    tk.mark_compute_start()
    _burn_until(time.monotonic_ns() + 200_000)
    tk.mark_compute_end()
    tk.compute(5_000)
    assert tk.stats._nc == 2
    assert tk.stats._compute[0] >= 200_000 and tk.stats._compute[1] == 5_000


def test_external_ticker_counts_events_without_jitter_or_overruns():
    ex = ExternalTicker(100.0)
    assert [ex.tick() for _ in range(5)] + [ex.wait()] == [1, 2, 3, 4, 5, 6]
    ex.compute(12_000)
    s = ex.summary()
    assert (s["ticks"], s["overruns"], s["rate_hz"]) == (6, 0, 100.0)
    assert s["jitter_us"]["p99"] is None
    assert s["compute_us"]["p50"] == 12.0
    assert ex.period_ns == 10_000_000


@pytest.mark.parametrize("rate", [0.0, -5.0, float("nan"), float("inf")])
def test_bad_rate_is_refused_naming_the_field(rate):
    with pytest.raises(ValueError, match="loop.rate_hz"):
        Ticker(rate)
    with pytest.raises(ValueError, match="loop.rate_hz"):
        ExternalTicker(rate)


def test_bad_spin_is_refused_naming_the_field():
    with pytest.raises(ValueError, match="loop.spin_us"):
        Ticker(100.0, spin_us=float("nan"))
    with pytest.raises(ValueError, match="loop.spin_us"):
        Ticker(100.0, spin_us=-1.0)


def test_summary_is_plain_json_types():
    import json

    tk = Ticker(500.0)
    for _ in range(3):
        tk.wait()
        tk.compute(1000)
    s = tk.summary()
    assert json.loads(json.dumps(s)) == s
    assert not any(isinstance(v, np.generic) for v in s["jitter_us"].values())


def test_robot_dt_counts_whole_periods_of_robot_time_and_caps_a_stall():
    p = 0.01
    assert robot_dt(None, 5.0, p) == p  # first sample
    assert robot_dt(5.0, 5.01, p) == pytest.approx(p)
    assert robot_dt(5.0, 5.0, p) == 0.0  # the same sample again: no time passed
    assert robot_dt(5.0, 5.0301, p) == pytest.approx(3 * p)  # two ticks missed
    assert robot_dt(5.0, 9.0, p) == pytest.approx(MAX_TICK_PERIODS * p)  # a stall
    assert robot_dt(5.0, 0.01, p) == p  # the robot side restarted


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 100, 101, 4096, 65536])
def test_ring_percentiles_are_numpys_linear_percentiles_exactly(n):
    from crawld.daemon.percentiles import p50_p99
    rng = np.random.default_rng(n)
    for values in (rng.integers(0, 10**7, n), rng.integers(0, 5, n),  # many ties
                   np.sort(rng.integers(-10**6, 10**6, n))[::-1].copy()):  # reversed order
        ring = values.astype(np.int64)
        keep = ring.copy()
        got = p50_p99(ring, n, np.zeros(n, np.int64))
        assert got == tuple(float(v) for v in np.percentile(ring, [50, 99]))
        assert ring.tobytes() == keep.tobytes()  # the ring itself is not reordered


def test_summary_percentiles_cover_only_the_filled_part_of_the_ring():
    st = LoopStats(100.0, capacity=1024)
    for ns in (5_000, 1_000, 3_000):
        st.record_compute(ns)
    assert st.summary()["compute_us"] == {"p50": 3.0, "p99": 4.96, "max": 5.0}


def test_status_may_reuse_percentiles_a_second_old_but_counts_and_maxima_are_live():
    st = LoopStats(100.0)
    st.record_compute(4_000)
    assert st.summary(max_age_s=60)["compute_us"] == {"p50": 4.0, "p99": 4.0, "max": 4.0}
    st.record_compute(9_000)
    st.ticks = 2
    again = st.summary(max_age_s=60)
    assert again["compute_us"] == {"p50": 4.0, "p99": 4.0, "max": 9.0} and again["ticks"] == 2
    assert st.summary()["compute_us"]["p50"] == 6.5  # max_age_s 0 (the default): fresh
