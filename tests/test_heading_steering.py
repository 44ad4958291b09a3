"""Heading estimation from the gyro and the closed steering loop, as pure functions: what the
controller sees of a turn, and what it does about it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from crawld.daemon import commands
from crawld.core import heading, steering, turning
from crawld.config import CommandConfig, ExtendedConfig, ImuConfig, TurnConfig
from crawld.core.rotations import rot_x, rot_y, rot_z

DT = 0.01
PITCH = math.radians(57.0)  # the crawl posture's torso pitch


def body_gyro(yaw_rate: float, roll: float, pitch: float) -> np.ndarray:
    """The body-frame gyro of a torso at (roll, pitch) turning about the world vertical."""
    r = rot_z(0.3) @ rot_y(pitch) @ rot_x(roll)
    return r.T @ np.array([0.0, 0.0, yaw_rate])


@pytest.mark.parametrize("roll", [0.0, 0.2, -0.3])
def test_heading_step_reads_a_turn_about_the_vertical_at_the_crawl_pitch(roll):
    # at 57° pitch most of a turn shows on the gyro's x axis, not z: reading z alone is wrong
    g = body_gyro(0.1, roll, PITCH)
    assert heading.heading_step(0.0, (roll, PITCH, 0.0), g, DT) / DT == pytest.approx(0.1, rel=1e-9)
    assert abs(g[2] - 0.1) > 0.04


def test_bias_learned_while_still_keeps_heading_from_drifting():
    est = heading.HeadingEstimator(ImuConfig(), DT)
    rng = np.random.default_rng(0)
    bias = np.radians([0.5, -0.5, 0.5])
    angles = np.array([0.0, PITCH, 0.0])
    noise = math.radians(0.05)
    for _ in range(200):  # 2 s still in posture
        g = bias + noise * rng.standard_normal(3)
        est.update(g, angles, est.still(np.zeros(26), g), 0.8)
    h0 = est.heading
    for _ in range(6000):  # a minute crawling, not turning
        est.update(bias + noise * rng.standard_normal(3), angles, False, 0.8)
    assert abs(math.degrees(est.heading - h0)) < 1.0
    # without the bias estimate the same minute would have drifted ~1 °/s
    raw = 0.0
    for _ in range(6000):  # the same minute with the bias uncorrected
        raw = heading.heading_step(raw, angles, bias, DT)
    assert abs(math.degrees(raw)) > 50


def test_moving_joints_are_not_taken_for_stillness():
    est = heading.HeadingEstimator(ImuConfig(), DT)
    dq = np.zeros(26)
    dq[3] = 0.5
    assert not est.still(dq, np.zeros(3))
    assert not est.still(np.zeros(26), np.radians([0, 0, 10.0]))
    assert est.still(np.zeros(26), np.zeros(3))


def test_cycle_mean_cancels_the_crawls_own_yaw_oscillation():
    period, amp, turn = 0.8, math.radians(5.0), math.radians(2.0)
    est = heading.HeadingEstimator(ImuConfig(), DT)
    angles = np.array([0.0, PITCH, 0.0])
    for i in range(1000):
        t = i * DT
        rate = turn + amp * 2 * math.pi / period * math.cos(2 * math.pi * t / period)
        est.update(body_gyro(rate, 0.0, PITCH), angles, False, period)
    assert math.degrees(est.rate_mean) == pytest.approx(2.0, abs=0.05)
    assert abs(math.degrees(est.rate) - 2.0) > 5  # the instantaneous rate swings ±39 °/s


def _plant(cfg: TurnConfig, gain_dps: float, drift_dps: float, rate_cmd: float, seconds: float,
           stride_gain_dps: float = 0.0):
    """A robot whose cycle-mean yaw rate is gain·(hip-roll effort) + stride + drift."""
    st = steering.Steering(cfg)
    h = 0.0
    for _ in range(int(seconds / DT)):
        u = st.update(rate_cmd, h, 0.8, DT)
        hr = max(-1.0, min(1.0, u))
        h += (gain_dps * hr + stride_gain_dps * (u - hr) + drift_dps) * DT
    return st, h


def test_heading_is_held_against_a_drift_at_turn_zero():
    st, h = _plant(TurnConfig(), gain_dps=1.7, drift_dps=-0.6, rate_cmd=0.0, seconds=120)
    assert abs(h) < 0.5
    assert st.u > 0.3  # holding against a right drift takes a steady left effort
    assert not st.saturated


def test_turn_zero_holds_the_heading_of_the_command_not_of_when_steering_starts():
    st = steering.Steering(TurnConfig())
    st.command(hold_deg=0.0)  # `start` (or turn 0) given while heading 0
    h = 12.0  # the crawl's start-up yawed it 12° left before steering could act
    for _ in range(int(60 / DT)):
        u = st.update(0.0, h, 0.8, DT)
        h += 1.7 * max(-1.0, min(1.0, u)) * DT
    assert abs(h) < 0.5  # back on the commanded heading, not held at +12°
    st.command(hold_deg=None)  # a turn command: the rate is tracked from where it is
    st.update(1.0, h, 0.8, DT)
    assert st.ref == pytest.approx(h + 1.0 * 0.8 / 2 + 1.0 * DT)


def test_yaw_rate_set_point_is_tracked_with_stride_beyond_hip_roll():
    # hip roll alone gives 1.2 °/s; 2 °/s needs the stride asymmetry too
    st, h = _plant(TurnConfig(), gain_dps=1.2, drift_dps=0.0, rate_cmd=2.0, seconds=60,
                   stride_gain_dps=3.0)
    assert h == pytest.approx(120.0, abs=4.0)
    assert st.u > 1.0 and not st.saturated


def test_an_unreachable_rate_is_reported_saturated_and_does_not_wind_up():
    cfg = TurnConfig()
    st, h = _plant(cfg, gain_dps=0.2, drift_dps=0.0, rate_cmd=-2.0, seconds=60)
    assert st.saturated and st.u == -turning.effort_max(cfg)
    assert st.ref - h >= -cfg.lead_deg - 2.0  # the reference stayed near the robot


def test_allocate_splits_hip_roll_about_the_straight_amplitude_then_shortens_the_inner_stride():
    ext, cfg = ExtendedConfig(), TurnConfig()
    al, ar, stride, sweep = turning.allocate(0.5, ext, cfg)  # left: the left sways less
    assert al < ext.hip_roll_amp < ar and stride == (1.0, 1.0)
    assert al + ar == pytest.approx(2 * ext.hip_roll_amp)  # the mean sway, so the Fig 9 cycle, kept
    assert ar - al == pytest.approx(0.5 * cfg.diff_max)
    al, ar, stride, sweep = turning.allocate(-turning.effort_max(cfg), ext, cfg)
    assert al - ar == pytest.approx(cfg.diff_max)
    assert stride == pytest.approx((1.0, 1.0 - cfg.stride_max))
    # near the paper's bound the split shrinks: both amplitudes stay inside [0, 0.25]
    al, ar, _, _ = turning.allocate(1.0, ExtendedConfig(hip_roll_amp=0.24), TurnConfig(diff_max=0.2))
    assert 0.0 <= al <= ar <= 0.25


def test_by_stride_the_loop_shortens_the_inner_strokes_from_the_first_unit_and_keeps_hip_roll():
    # the iCub's channel (its hip rolls turn it the wrong way, docs/icub.md)
    ext, cfg = ExtendedConfig(), TurnConfig(method="stride", stride_gain=0.05, stride_max=0.4)
    al, ar, stride, _ = turning.allocate(0.5, ext, cfg)  # left: the left strokes shorter
    assert al == ar == ext.hip_roll_amp
    assert stride == pytest.approx((1.0 - 0.025, 1.0))
    assert turning.effort_max(cfg) == pytest.approx(8.0)  # stride_max in units of stride_gain
    assert turning.allocate(-8.0, ext, cfg)[2] == pytest.approx((1.0, 0.6))
    # below stride_min_speed the stride does not steer: the unit left sweeps the arms only
    assert turning.effort_max(cfg, cfg.stride_min_speed - 0.1) == 1.0
    assert turning.allocate(0.5, ext, cfg, cfg.stride_min_speed - 0.1)[2] == (1.0, 1.0)
    # both: the hip rolls split and the strokes shorten together, from the first unit
    both = TurnConfig(method="both", stride_gain=0.05)
    al, ar, stride, _ = turning.allocate(0.5, ext, both)
    assert al < ar and stride == pytest.approx((0.975, 1.0))
    assert turning.effort_max(both) == pytest.approx(8.0)
    # the NAO's hiproll keeps its order: the hip-roll unit, then the stride range beyond
    assert turning.effort_max(TurnConfig()) == pytest.approx(2.0)


def test_a_stride_loop_without_a_stride_to_turn_by_is_refused_naming_the_fields():
    with pytest.raises(ValueError, match="stride_gain = 0.0.*method = stride.*allowed: > 0"):
        TurnConfig(method="stride", stride_gain=0.0)
    with pytest.raises(ValueError, match="stride_max = 0.0"):
        TurnConfig(method="stride", stride_max=0.0)
    assert TurnConfig(method="stride", stride_max=0.0, control="open").stride_max == 0.0


def test_the_slow_crawl_sweeps_its_arms_toward_the_turn_and_the_faster_crawl_does_not():
    ext, cfg = ExtendedConfig(), TurnConfig()
    sweep = steering.Steering(cfg).sweep_max
    assert sweep(0.3) > 0.0 and sweep(1.0) == 0.0
    assert turning.allocate(0.6, ext, cfg, 0.3, sweep(0.3))[3] == pytest.approx(0.6 * sweep(0.3))
    assert turning.allocate(-3.0, ext, cfg, 0.3, sweep(0.3))[3] == pytest.approx(-sweep(0.3))
    assert turning.allocate(0.6, ext, cfg, 1.0, sweep(1.0))[3] == 0.0
    assert turning.open_loop(1.0, ext, cfg)[3] == 0.0  # the paper's eq 9 map has no sweep


def test_max_rate_follows_the_documented_curve_or_a_constant():
    cfg = TurnConfig(max_rate_dps=[(0.5, 1.0), (1.5, 3.0)])
    assert steering.max_rate_dps(cfg, 1.0) == pytest.approx(2.0)
    assert steering.max_rate_dps(cfg, 2.0) == pytest.approx(3.0)
    assert steering.max_rate_dps(TurnConfig(max_rate_dps=1.5), 0.7) == 1.5
    assert all(steering.max_rate_dps(TurnConfig(), s) >= 1.5 for s in np.arange(0.5, 1.61, 0.05))
    for c in (cfg, TurnConfig(), TurnConfig(max_rate_dps=1.5)):  # the loop's own lookup agrees
        st = steering.Steering(c)
        for s in np.arange(0.0, 2.5, 0.01):
            assert st.max_rate(s) == pytest.approx(steering.max_rate_dps(c, s), abs=1e-12)


def _vel(vx, wz) -> bytes:
    return json.dumps({"vx": vx, "wz": wz}).encode()


def test_vel_maps_vx_through_the_speed_curve_and_wz_to_the_rate_loop():
    c, t = CommandConfig(), TurnConfig()
    speed, turn, vx, wz = commands.parse("vel", _vel(0.124, 0.0), c, t)
    assert speed == pytest.approx(1.0) and turn == 0.0 and vx == 0.124
    speed, turn, vx, wz = commands.parse("vel", _vel(0.10, 0.03), c, t)
    top = math.radians(steering.max_rate_dps(t, speed))
    assert 0.6 < speed < 1.0 and turn * top == pytest.approx(0.03) and wz == 0.03
    assert commands.parse("vel", _vel(0, 0), c, t) == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("payload, names", [
    (_vel(5, 0), "vel.vx (m/s)"), (_vel(0.1, 1.0), "vel.wz (rad/s)"), (_vel(0, 0.02), "vx 0"),
    (b'{"vx": 0.1}', "exactly"), (b"0.1 0.0", "malformed"), (_vel("fast", 0), "vel.vx"),
    (b'{"vx": NaN, "wz": 0}', "vel.vx")])
def test_vel_outside_what_the_gait_reaches_is_refused_naming_the_range(payload, names):
    with pytest.raises(commands.CommandError, match="vel") as e:
        commands.parse("vel", payload, CommandConfig(), TurnConfig())
    assert names in str(e.value)
    if payload == _vel(5, 0):
        lo, hi = commands.vx_range(CommandConfig())
        assert f"[{round(lo, 4):g}, {round(hi, 4):g}]" in str(e.value)


def test_a_late_sample_integrates_the_robot_time_it_stands_for():
    # ticks that came late (each sample standing for 1, 2 or 3 periods) read the same turn as
    # one sample every period: the heading keeps the robot's time, not the tick count
    g = body_gyro(math.radians(10.0), 0.0, PITCH)
    angles = np.array([0.0, PITCH, 0.0])
    every, late = (heading.HeadingEstimator(ImuConfig(), DT) for _ in range(2))
    for _ in range(300):
        every.update(g, angles, False, 1.0)
    for k in [1, 2, 3] * 50:
        late.update(g, angles, False, 1.0, periods=k)
    assert math.degrees(late.heading) == pytest.approx(30.0, rel=1e-9)
    assert late.heading == pytest.approx(every.heading, rel=1e-12)
    assert late.heading_mean == pytest.approx(every.heading_mean, rel=1e-12)


def test_gain_schedule_scales_the_heading_feedback_by_speed_not_the_feed_forward():
    cfg = TurnConfig(gain_by_speed=[(1.3, 1.0), (1.6, 0.6)], ki=0.0)
    efforts = {}
    for speed in (1.0, 1.45, 1.6, 2.0):
        st = steering.Steering(cfg)
        st.speed = speed
        st.command(0.0)  # hold heading 0
        efforts[speed] = st.update(0.0, -2.0, 1.0, DT)  # 2° right of it: steer left
    assert efforts[1.0] == pytest.approx(cfg.kp * 2.0)
    assert efforts[1.45] == pytest.approx(0.8 * cfg.kp * 2.0)
    assert efforts[1.6] == efforts[2.0] == pytest.approx(0.6 * cfg.kp * 2.0)
    st = steering.Steering(cfg)
    st.speed = 1.6
    st.command(None)
    # 1 °/s: the feed-forward in full, the reference's first step (1 °/s × DT) at 0.6
    assert st.update(1.0, 0.0, 1.0, DT) == pytest.approx(cfg.kff * 1.0 + 0.6 * cfg.kp * DT)


@pytest.mark.parametrize("bad", ["[[1.6, -0.5]]", "[[1.6, 0.6], [1.3, 1.0]]", "11", "[]"])
def test_a_bad_gain_schedule_is_refused_naming_it(bad):
    from crawld import config
    with pytest.raises(config.ConfigError, match="gain_by_speed"):
        config.load(None, [f"turn.gain_by_speed={bad}"])


def test_default_gain_schedule_is_gentler_only_strictly_between_1_05_and_1_2_and_at_the_top():
    """The full gains broke into a limit cycle at 1.1–1.15 (effort bang-bang between its
    bounds, 23 % short, docs/gait.md): × 0.6 there, and every other speed keeps the gains it
    was measured with (so its tracking runs stand)."""
    new = steering.Curve(TurnConfig().gain_by_speed)
    before = steering.Curve([(1.3, 1.0), (1.6, 0.6)])
    assert new(1.1) == new(1.15) == pytest.approx(0.6)
    for k in range(30, 165, 5):  # the issue-26 grid's speeds, 0.3..1.6
        speed = k / 100
        if not 1.05 < speed < 1.2:
            assert new(speed) == pytest.approx(before(speed)), speed
