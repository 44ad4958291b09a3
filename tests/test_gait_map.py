"""The extended map (Fig 4 right, eq 8) and the turn mapping (eq 9), pure: which joint follows
which cell, in which phase, inside NAO's limits, and the turn command inside the paper's ranges."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crawld.core import extended, turning
from crawld.robots import NAO as robot
from crawld.config import ExtendedConfig, TurnConfig

P = robot.crawl()
EXT = ExtendedConfig()
I = robot.index
OMEGA = 2.4 * math.pi


def targets(x, y, **kw):
    return extended.joint_targets(robot, np.asarray(x, float), np.asarray(y, float), P, EXT, OMEGA, **kw)


def on_cycle(theta: float) -> tuple[np.ndarray, np.ndarray]:
    """All four cells at phase θ of the unit limit cycle (x = cos θ, y = sin θ)."""
    return np.full(4, math.cos(theta)), np.full(4, math.sin(theta))


def test_pitch_joints_move_the_limb_forward_when_x_is_positive():
    q = targets(np.ones(4), np.zeros(4))
    for side in "LR":
        assert q[I[side + "ShoulderPitch"]] < P[I[side + "ShoulderPitch"]]  # hand forward
        assert q[I[side + "HipPitch"]] < P[I[side + "HipPitch"]]  # knee forward


def test_elbow_bends_most_in_mid_swing_and_least_in_mid_stance():
    bend = {}
    for name, theta in (("mid_stance", math.pi / 2), ("mid_swing", -math.pi / 2)):
        q = targets(*on_cycle(theta))
        bend[name] = (abs(q[I["LElbowRoll"]] - P[I["LElbowRoll"]]),
                      abs(q[I["RElbowRoll"]] - P[I["RElbowRoll"]]))
    assert bend["mid_swing"][0] == pytest.approx(bend["mid_swing"][1])  # mirrored
    assert bend["mid_swing"][0] > 0.5  # rad: the hand really lifts
    assert bend["mid_stance"][0] < 0.2 * bend["mid_swing"][0]


def test_elbows_bend_inward_on_both_sides():
    q = targets(*on_cycle(-math.pi / 2))
    assert q[I["LElbowRoll"]] < P[I["LElbowRoll"]]  # left bends negative
    assert q[I["RElbowRoll"]] > P[I["RElbowRoll"]]  # right bends positive


def test_hip_roll_follows_the_hip_pitch_cell_outward_when_the_knee_is_forward():
    cfg = EXT.model_copy(update={"hip_roll_phase": "x"})
    fwd = extended.joint_targets(robot, np.ones(4), np.zeros(4), P, cfg, OMEGA)
    back = extended.joint_targets(robot, -np.ones(4), np.zeros(4), P, cfg, OMEGA)
    # outward = + on the left, − on the right (mirror)
    assert fwd[I["LHipRoll"]] > P[I["LHipRoll"]] > back[I["LHipRoll"]]
    assert fwd[I["RHipRoll"]] < P[I["RHipRoll"]] < back[I["RHipRoll"]]


def test_hip_roll_amplitudes_scale_each_side_separately():
    cfg = EXT.model_copy(update={"hip_roll_phase": "x"})
    x = np.ones(4)
    q = extended.joint_targets(robot, x, np.zeros(4), P, cfg, OMEGA, al=0.05, ar=0.2)
    assert q[I["LHipRoll"]] - P[I["LHipRoll"]] == pytest.approx(0.05)
    assert P[I["RHipRoll"]] - q[I["RHipRoll"]] == pytest.approx(0.2)


def test_unknown_roll_phase_is_refused_by_name():
    with pytest.raises(ValueError, match="roll phase = 'z'.*swing, x, y"):
        extended.roll_signal(np.zeros(2), np.zeros(2), "z")


def test_joints_outside_the_map_hold_the_posture():
    q = targets(*on_cycle(0.7))
    mapped = {"ShoulderPitch", "HipPitch", "ElbowRoll", "ShoulderRoll", "HipRoll", "KneePitch"}
    for i, name in enumerate(robot.names):
        if name[1:] not in mapped:
            assert q[i] == P[i], name


NO_LIFT = EXT.model_copy(update={"knee_lift_roll": 0.0, "knee_lift_knee": 0.0})
LIFT = EXT.model_copy(update={"knee_lift_roll": 0.5, "knee_lift_knee": 0.25})  # docs/gait.md "Floors"


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.5, 1.5), min_size=8, max_size=8), st.floats(0.5, 20.0))
def test_knee_lift_zero_leaves_the_map_unchanged(v, tau):
    """knee_lift_roll = knee_lift_knee = 0: KneePitch holds the posture and HipRoll is the
    eq 9 roll alone, bit for bit, whatever τ (the map as it was before the lift)."""
    x, y = np.array(v[:4]), np.array(v[4:])
    cfg = NO_LIFT.model_copy(update={"knee_lift_tau": tau})
    q = extended.joint_targets(robot, x, y, P, cfg, OMEGA)
    roll = P.copy()
    roll[robot.map_index[extended.HIP_ROLL]] += extended.SIDE * cfg.hip_roll_amp * extended.roll_signal(
        x[extended.LEG], y[extended.LEG], cfg.hip_roll_phase)
    np.testing.assert_array_equal(q[robot.map_index[extended.KNEE_PITCH]], P[robot.map_index[extended.KNEE_PITCH]])
    np.testing.assert_array_equal(q[robot.map_index[extended.HIP_ROLL]],
                                  robot.clip(roll)[robot.map_index[extended.HIP_ROLL]])


def lift_of(theta: float, cfg=LIFT) -> tuple[np.ndarray, np.ndarray]:
    """(HipRoll, KneePitch) change the knee lift adds at phase θ of every cell, L and R."""
    x, y = on_cycle(theta)
    with_lift = extended.joint_targets(robot, x, y, P, cfg, OMEGA)
    without = extended.joint_targets(robot, x, y, P, NO_LIFT, OMEGA)
    return (with_lift[robot.map_index[extended.HIP_ROLL]] - without[robot.map_index[extended.HIP_ROLL]],
            with_lift[robot.map_index[extended.KNEE_PITCH]] - without[robot.map_index[extended.KNEE_PITCH]])


def test_the_knee_lifts_in_swing_only_abducting_both_hips_and_folding_both_knees():
    roll, knee = lift_of(-math.pi / 2)  # mid-swing: the Gaussian's peak, 1
    np.testing.assert_allclose(roll, [LIFT.knee_lift_roll, -LIFT.knee_lift_roll])  # outward
    np.testing.assert_allclose(knee, [LIFT.knee_lift_knee, LIFT.knee_lift_knee])  # folded
    for theta in np.linspace(0.25 * math.pi, 0.75 * math.pi, 11):  # mid-stance ± 45°
        r, k = lift_of(theta)
        assert np.all(np.abs(r) < 0.05 * LIFT.knee_lift_roll), theta
        assert np.all(np.abs(k) < 0.05 * LIFT.knee_lift_knee), theta


def test_the_knee_lift_leaves_hip_pitch_and_so_the_measured_x_alone():
    x, y = on_cycle(-math.pi / 2)
    a = extended.joint_targets(robot, x, y, P, LIFT, OMEGA)
    b = extended.joint_targets(robot, x, y, P, NO_LIFT, OMEGA)
    assert not np.array_equal(a, b)  # the lift moves the hips and knees...
    np.testing.assert_array_equal(a[robot.map_index[extended.HIP_PITCH]], b[robot.map_index[extended.HIP_PITCH]])  # ...not the pitch
    np.testing.assert_allclose(extended.measured_x(robot, a, P, LIFT), x, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=8, max_size=8),
       st.floats(0.0, 0.25), st.floats(0.0, 0.25), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_targets_stay_inside_nao_limits_for_any_cell_state(v, al, ar, kl, kr):
    q = targets(v[:4], v[4:], al=al, ar=ar, stride=(kl, kr))
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-1.2, 1.2), min_size=4, max_size=4), st.floats(0.3, 1.0))
def test_measured_x_inverts_the_pitch_map(x, k):
    x = np.array(x)
    q = targets(x, np.zeros(4), stride=(k, 1.0))
    np.testing.assert_allclose(extended.measured_x(robot, q, P, EXT, (k, 1.0)), x, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1, 1), st.sampled_from(["hiproll", "both"]), st.floats(0.02, 0.2))
def test_turn_keeps_al_ar_inside_the_papers_ranges(turn, method, diff_max):
    cfg = TurnConfig(method=method, diff_max=diff_max)
    al, ar = turning.hip_roll_amplitudes(turn, EXT, cfg)
    assert 0.0 <= al <= 0.25 and 0.0 <= ar <= 0.25
    assert abs(al - ar) <= 0.2 + 1e-12
    assert abs(al - ar) == pytest.approx(min(diff_max, EXT.hip_roll_amp) * abs(turn))


def test_left_turn_gives_the_left_hip_the_smaller_amplitude_as_in_fig_8():
    cfg = TurnConfig(method="hiproll", diff_max=0.1)
    ext = EXT.model_copy(update={"hip_roll_amp": 0.25})
    assert turning.hip_roll_amplitudes(1.0, ext, cfg) == pytest.approx((0.15, 0.25))
    assert turning.hip_roll_amplitudes(-1.0, ext, cfg) == pytest.approx((0.25, 0.15))
    assert turning.hip_roll_amplitudes(0.0, ext, cfg) == (0.25, 0.25)


@pytest.mark.parametrize("method, hip, stride", [("hiproll", True, False), ("stride", False, True),
                                                 ("both", True, True)])
def test_turn_method_selects_hip_roll_and_or_stride(method, hip, stride):
    cfg = TurnConfig(method=method)
    al, ar = turning.hip_roll_amplitudes(1.0, EXT, cfg)
    kl, kr = turning.stride_factors(1.0, cfg)
    assert (al < ar) == hip
    assert (kl < kr) == stride  # left turn: shorter stroke on the left (inner) side
    assert turning.stride_factors(-1.0, cfg)[1] <= turning.stride_factors(-1.0, cfg)[0]
