"""The protection's state machine: warn, slow, rest and fault from joint temperature, the robot's
own status and the battery; hysteresis; bad values refused and counted, never taken as cool."""

from types import SimpleNamespace

import numpy as np

from crawld.config import ProtectConfig
from crawld.core.protect import Protection
from crawld.link import protocol
from crawld.robots import NAO

HAS = protocol.HAS_TEMPERATURE | protocol.HAS_TEMP_STATUS | protocol.HAS_BATTERY
KNEE = NAO.index["LKneePitch"]


CLOCK = iter(range(10**6))


def sample(knee_c=30.0, status=0, battery=0.9, t=None, has=HAS, temps=None):
    temp = np.full(NAO.n_joints, 30.0) if temps is None else np.asarray(temps, dtype=float)
    temp[KNEE] = knee_c
    st = np.zeros(NAO.n_joints, dtype=np.uint8)
    st[KNEE] = status
    t = next(CLOCK) * 0.1 if t is None else t  # each sample a judgement: 10 Hz of robot time
    return SimpleNamespace(temperature=temp, temp_status=st, battery=battery, has=has, sim_time=t)


def protection():
    return Protection(ProtectConfig(), NAO.names)  # warn 60, slow 65, rest 70, resume 55


def test_warn_names_the_hottest_joint_and_slow_scales_the_cadence_by_the_documented_law():
    p = protection()
    assert p.update(sample(61.0), "crawling", False) == ""
    assert p.state == "warn" and p.snapshot()["temperature_c"] == {"max": 61.0,
                                                                   "joint": "LKneePitch"}
    p.update(sample(67.5), "crawling", False)
    # factor = 1 − (1 − slow_min)·(T − slow_c)/(rest_c − slow_c) = 1 − 0.6 · 0.5
    assert p.state == "slow" and abs(p.factor - 0.7) < 1e-9


def test_hysteresis_keeps_slow_until_two_degrees_below_its_threshold():
    p = protection()
    p.update(sample(65.5), "crawling", False)
    p.update(sample(64.0), "crawling", False)
    assert p.state == "slow"
    p.update(sample(62.9), "crawling", False)
    assert p.state == "warn" and p.factor == 1.0
    p.update(sample(58.5), "crawling", False)
    assert p.state == "warn"
    p.update(sample(57.9), "crawling", False)
    assert p.state == "ok" and p.reason is None


def test_rest_c_orders_the_rest_then_the_fault_naming_joint_and_temperature():
    p = protection()
    assert p.update(sample(70.2), "crawling", False) == "rest"
    assert p.state == "rest" and p.reason == "overheated: LKneePitch 70.2 °C"
    assert p.update(sample(69.0), "resting", False) == ""  # lying down: let it finish
    assert p.update(sample(69.0), "resting", True) == "fault"  # rested: the fault
    assert p.state == "fault" and [e[1] for e in p.timeline] == ["rest", "fault"]
    assert p.update(sample(50.0), "fault", True) == ""  # latched: cool is not enough by itself


def test_start_is_refused_naming_the_hottest_joint_until_all_are_below_resume_c():
    p = protection()
    p.update(sample(71.0), "crawling", False)
    p.update(sample(56.0), "fault", True)
    why = p.refuse_start()
    assert "LKneePitch at 56.0 °C" in why and "protect.resume_c 55" in why
    p.update(sample(54.0), "fault", True)
    assert p.refuse_start() == "" and p.state == "ok" and p.latched == ""


def test_robot_status_2_rests_now_and_status_3_faults_at_once():
    p = protection()
    assert p.update(sample(40.0, status=2), "crawling", False) == "rest"
    assert "very hot (robot status 2)" in p.reason
    q = protection()
    assert q.update(sample(40.0, status=3), "crawling", False) == "fault"
    assert q.reason == "LKneePitch critically hot (robot status 3)"
    assert "status 3" in q.refuse_start()
    q.update(sample(40.0, status=0), "fault", False)
    assert q.refuse_start() == ""  # status back to 0: start works


def test_battery_below_battery_rest_rests_with_battery_low():
    p = protection()
    assert p.update(sample(battery=0.099), "crawling", False) == "rest"
    assert p.reason == "battery low"
    assert "battery low" in p.refuse_start()


def test_a_nan_temperature_or_a_status_of_7_is_refused_counted_and_never_taken_as_cool():
    p = protection()
    p.update(sample(68.0), "crawling", False)
    p.update(sample(float("nan")), "crawling", False)
    p.update(sample(68.0, status=7), "crawling", False)
    p.update(sample(1e6), "crawling", False)  # implausible
    assert p.refused == 3 and p.state == "slow"
    assert p.temperature[KNEE] == 68.0 and p.status[KNEE] == 0


def test_a_backend_without_temperature_leaves_every_joint_unknown_not_zero():
    p = protection()
    s = sample(has=protocol.HAS_BATTERY)
    s.temperature = np.full(NAO.n_joints, np.nan)
    assert p.update(s, "crawling", False) == ""
    snap = p.snapshot()
    assert snap["temperature_c"] == {"max": None, "joint": None}
    assert snap["protect"]["peak_temperature_c"] == {} and snap["protect"]["battery"] == 0.9
    assert p.refused == 0 and p.state == "ok"


def test_the_peak_per_joint_is_kept_and_reported():
    p = protection()
    p.update(sample(62.0), "crawling", False)
    p.update(sample(50.0), "crawling", False)
    assert p.snapshot()["protect"]["peak_temperature_c"]["LKneePitch"] == 62.0


def test_a_warm_robot_not_taken_down_may_start_below_rest_c():
    p = protection()
    p.update(sample(63.0), "idle", False)
    assert p.refuse_start() == ""
    p.update(sample(70.5), "idle", False)
    assert "LKneePitch at 70.5 °C" in p.refuse_start()


def test_samples_within_a_tenth_of_a_second_are_judged_once():
    p = protection()
    p.update(sample(61.0, t=100.0), "crawling", False)
    p.update(sample(75.0, t=100.05), "crawling", False)  # 50 ms later: not judged yet
    assert p.state == "warn"
    assert p.update(sample(75.0, t=100.1), "crawling", False) == "rest"


def test_protect_reads_the_protocols_own_bits_and_unknown_status():
    from crawld.core import protect

    assert (protect.HAS_TEMPERATURE, protect.HAS_TEMP_STATUS, protect.HAS_BATTERY,
            protect.STATUS_UNKNOWN) == (protocol.HAS_TEMPERATURE, protocol.HAS_TEMP_STATUS,
                                        protocol.HAS_BATTERY, protocol.STATUS_UNKNOWN)
