"""The simulated heat and battery models hold to their own analytic solutions."""

import math

import numpy as np
import pytest

from crawld.core import thermal
from crawld.robots import NAO


def model(**kw):
    base = dict(ambient_c=25.0, t0_c=25.0, r_th=20.0, tau_s=240.0, capacity_wh=48.6,
                base_w=15.0, charge0=1.0)
    base.update(kw)
    return thermal.ThermalModel(NAO.names, NAO.effort, **base)


def test_a_held_torque_settles_at_ambient_plus_joule_loss_times_thermal_resistance():
    m, tau = model(), 0.5 * NAO.effort  # half the rated torque on every joint
    for _ in range(20000):  # 2000 s = 8.3 time constants at 0.1 s steps
        m.step(0.1, tau, np.zeros(NAO.n_joints))
    i = 0.5 * m.i_nominal  # I = (τ / effort) · I_nominal
    np.testing.assert_allclose(m.temperature, 25.0 + i * i * m.r_winding * 20.0, rtol=1e-3)
    assert m.temperature.max() > 30  # the steady rise is not negligible


@pytest.mark.parametrize("dt", [0.01, 0.5, 10.0])
def test_one_time_constant_covers_63_percent_of_the_rise_at_any_step(dt):
    m, tau = model(), NAO.effort
    steady = thermal.steady_temperature(m.currents(tau) ** 2 * m.r_winding, 25.0, 20.0)
    for _ in range(round(240.0 / dt)):
        m.step(dt, tau, np.zeros(NAO.n_joints))
    np.testing.assert_allclose(m.temperature - 25.0, (1 - math.exp(-1)) * (steady - 25.0),
                               rtol=1e-6)


def test_a_hot_joint_with_no_load_cools_to_the_ambient_exponentially():
    m = model(t0_c=70.0)
    m.step(480.0, np.zeros(NAO.n_joints), np.zeros(NAO.n_joints))
    np.testing.assert_allclose(m.temperature, 25.0 + 45.0 * math.exp(-2), rtol=1e-9)


def test_the_battery_drains_by_base_load_plus_motor_power():
    m, tau, dq = model(charge0=0.5), 0.3 * NAO.effort, np.full(NAO.n_joints, 0.2)
    m.step(60.0, tau, dq)
    i = m.currents(tau)
    watts = 15.0 + float((i * i * m.r_winding).sum() + (tau * dq).sum())
    assert m.charge == pytest.approx(0.5 - watts * 60.0 / (48.6 * 3600.0))
    assert m.battery_current() == pytest.approx(-watts / thermal.SUPPLY_V)


def test_the_robot_status_rises_at_its_thresholds():
    m = model(t0_c=[74.9, 75.0, 80.0, 95.0] + [25.0] * (NAO.n_joints - 4))
    assert m.status()[:5].tolist() == [0, 1, 2, 3, 0]


def test_leg_motors_are_type_1_arms_2_wrists_and_hands_3():
    kinds = {n: thermal.motor_type(n) for n in ("LKneePitch", "RHipRoll", "LShoulderPitch",
                                                 "HeadYaw", "LWristYaw", "RHand")}
    assert kinds == {"LKneePitch": 1, "RHipRoll": 1, "LShoulderPitch": 2, "HeadYaw": 2,
                     "LWristYaw": 3, "RHand": 3}
