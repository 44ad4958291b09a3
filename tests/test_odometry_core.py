"""The odometry's maths (crawld.core.odometry), on synthetic contacts: a planted hand or knee
that moves back under the torso means the torso moved forward; the yaw is the gyro heading it
is given; no planted limb, no translation; a rolling knee pad is not a slipping one."""

import math

import numpy as np
import pytest

from crawld.core import odometry
from crawld.core.rotations import rot_y
from crawld.core.odometry import Odometry, stance_weight

DT = 0.01


def frame(x: float, y: float = 0.0, z: float = -0.15, r: np.ndarray | None = None) -> np.ndarray:
    f = np.eye(4)
    f[:3, 3] = x, y, z
    if r is not None:
        f[:3, :3] = r
    return f


def run(odom: Odometry, frames_seq, weights, heading=0.0, roll=0.0, pitch=0.0, window=1.0):
    for frames, w in zip(frames_seq, weights):
        odom.update(np.array(frames), np.asarray(w, float), roll, pitch, heading, window)
    return odom


def test_a_planted_contact_moving_backwards_under_the_torso_moves_it_forward():
    o = Odometry([0.0], DT)
    run(o, [[frame(0.20 - 0.001 * i)] for i in range(11)], [[1.0]] * 11)
    assert o.x == pytest.approx(0.010, abs=1e-12)
    assert o.y == pytest.approx(0.0, abs=1e-12)


def test_the_torso_moves_along_its_heading_in_the_odom_frame():
    o = Odometry([0.0], DT)
    run(o, [[frame(0.20 - 0.001 * i)] for i in range(11)], [[1.0]] * 11, heading=math.pi / 2)
    assert (o.x, o.y) == pytest.approx((0.0, 0.010), abs=1e-12)
    assert o.yaw == math.pi / 2


def test_the_yaw_is_the_gyro_heading_given_even_without_contacts():
    o = Odometry([0.0], DT)
    for h in (0.1, 0.2, 0.35):
        o.update(np.array([frame(0.2)]), np.zeros(1), 0.0, 0.0, h, 1.0)
    assert o.yaw == 0.35
    assert o.as_dict()["yaw_deg"] == pytest.approx(math.degrees(0.35), abs=1e-3)


def test_no_planted_contact_no_translation():
    o = Odometry([0.03, 0.03], DT)
    run(o, [[frame(0.2 - 0.01 * i), frame(0.1 + 0.01 * i, 0.1)] for i in range(20)],
        [[0.0, 0.0]] * 20)
    assert (o.x, o.y, o.distance) == (0.0, 0.0, 0.0)


def test_a_limb_counts_only_while_planted_over_the_whole_sample():
    # touch-down between two samples: the limb's travel before it landed is not the torso's
    o = Odometry([0.0], DT)
    run(o, [[frame(0.30)], [frame(0.20)], [frame(0.19)]], [[0.0], [1.0], [1.0]])
    assert o.x == pytest.approx(0.01, abs=1e-12)


def test_planted_limbs_are_averaged_by_their_weight():
    o = Odometry([0.0, 0.0], DT)
    run(o, [[frame(0.2), frame(0.1)], [frame(0.19), frame(0.07)]], [[3.0, 1.0]] * 2)
    assert o.x == pytest.approx((3 * 0.01 + 1 * 0.03) / 4, abs=1e-12)


def test_a_rolling_knee_pad_is_not_slipping_the_torso_stays():
    # the pad's centre moves forward by r·dθ as it rolls about +y over the floor: the point at
    # its bottom stays put, so the torso has not moved (a centre-only model would say −r·dθ)
    r, dtheta = 0.03, 0.02
    o = Odometry([r], DT)
    seq = [[frame(0.1 + r * dtheta * i, r=rot_y(dtheta * i))] for i in range(10)]
    run(o, seq, [[1.0]] * 10)
    assert abs(o.x) < 1e-4 * r * dtheta * 9 * 100  # second order in dθ only
    centre = Odometry([0.0], DT)
    run(centre, seq, [[1.0]] * 10)
    assert centre.x == pytest.approx(-r * dtheta * 9, rel=1e-9)


def test_the_level_frame_uses_the_imu_pitch():
    # pitched 90° nose down the torso's −z points backwards: a contact moving further along
    # it is moving back under the torso, so the torso moves forward
    o = Odometry([0.0], DT)
    run(o, [[frame(0.0, 0.0, -0.2 - 0.001 * i)] for i in range(11)], [[1.0]] * 11,
        pitch=math.pi / 2)
    assert o.x == pytest.approx(0.010, abs=1e-9)


def test_vx_and_wz_are_the_body_frame_means_over_the_window():
    o = Odometry([0.0], DT)
    for i in range(300):  # 1 mm back per 10 ms, turning at 0.05 rad/s
        o.update(np.array([frame(0.2 - 0.001 * i)]), np.ones(1), 0.0, 0.0, 0.05 * i * DT, 1.0)
    assert o.vx == pytest.approx(0.1, rel=1e-3)
    assert o.wz == pytest.approx(0.05, rel=1e-9)


def test_stance_weight_is_zero_in_swing_and_peaks_early_in_mid_stance():
    th = np.linspace(-math.pi + 0.01, math.pi - 0.01, 200)
    w = stance_weight(np.cos(th), np.sin(th))
    assert np.all(w[th < 0] == 0) and np.all(w[th > 0] > 0)
    assert th[np.argmax(w)] == pytest.approx(odometry.STANCE_CENTRE, abs=0.05)


def test_the_compiled_step_is_the_readable_displacement():
    rng = np.random.default_rng(5)
    radii = np.array([0.022, 0.022, 0.03, 0.03])

    def frames():
        f = np.tile(np.eye(4), (4, 1, 1))
        for k in range(4):
            f[k, :3, :3] = (odometry.world_rotation(*rng.uniform(-1, 1, 3)))
            f[k, :3, 3] = rng.uniform(-0.2, 0.2, 3)
        return f

    for _ in range(20):
        f0, f1 = frames(), frames()
        w0, w1 = (odometry.world_rotation(*rng.uniform(-0.5, 0.5, 3)) for _ in range(2))
        weight, weight0 = rng.uniform(0, 1, 4) * (rng.uniform(size=4) > 0.3), np.ones(4)
        out = np.zeros(2)
        total = odometry._step(f1, f0, radii, weight, weight0, w1, w0, out)
        both = weight > 0
        if not both.any():
            assert total == 0.0
            continue
        want = weight[both] @ odometry.displacement(f1[both], f0[both], radii[both], w1, w0)
        np.testing.assert_allclose(out, want / weight[both].sum(), atol=1e-14)
        w = np.zeros((3, 3))
        odometry._rotation(0.3, -0.2, 0.1, w)
        np.testing.assert_allclose(w, odometry.world_rotation(0.3, -0.2, 0.1), atol=1e-15)


def test_stance_weight1_is_stance_weight_of_one_limb():
    th = np.linspace(-math.pi, math.pi, 101)
    x, y = np.cos(th), np.sin(th)
    np.testing.assert_allclose([odometry.stance_weight1(a, b) for a, b in zip(x, y)],
                               stance_weight(x, y), rtol=1e-12, atol=0)
