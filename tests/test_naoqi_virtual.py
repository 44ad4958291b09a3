"""The virtual NAOqi answers NAOqi's documented calls over real libqi, and its joints behave like
a NAO's: still without stiffness, toward the target at the commanded speed with it."""

import time

import numpy as np
import pytest
import qi

from bridges.naoqi import virtual_client as vn
from bridges.naoqi.virtual import CYCLE_S
from bridges.naoqi.backends import BATTERY_KEY, IMU_KEYS, POSITION_KEYS
from bridges.naoqi.health import KEYS
from crawld.config import Config
from crawld.robots import NAO as robot
from crawld.link.zsession import free_port

from .conftest import wait_for

qi.logging.setFilters("-qi.path.sdklayout")


@pytest.fixture(scope="module")
def nao():
    proc = vn.Process(free_port(), "2.1.4.13").start()
    s = qi.Session()
    s.connect(proc.url)
    inspect = vn.Inspector(proc.url)
    yield s, inspect
    inspect.close()
    s.close()
    proc.stop()


def angle(motion, name):
    return motion.getAngles(name, True)[0]


def wait_cycles(inspect, n):
    """Wait until the model has run n more 10 ms cycles."""
    start = inspect.state()["steps"]
    wait_for(lambda: inspect.state()["steps"] >= start + n, what=f"{n} model cycles")


def test_body_names_are_crawlds_body_order_including_the_hands(nao):
    s, _ = nao
    assert s.service("ALMotion").getBodyNames("Body") == list(robot.names)


def test_joints_without_stiffness_stay_where_they_are(nao):
    s, inspect = nao
    m = s.service("ALMotion")
    m.setStiffnesses("LArm", 0.0)
    start = angle(m, "LElbowYaw")
    m.setAngles(["LElbowYaw"], [start + 0.5], 1.0)
    wait_cycles(inspect, 30)
    assert angle(m, "LElbowYaw") == pytest.approx(start, abs=1e-6)
    assert inspect.calls("setAngles")[-1][3]["angles"] == pytest.approx([start + 0.5])


def test_stiff_joints_move_to_the_target_no_faster_than_the_fraction_of_max_speed(nao):
    s, inspect = nao
    m = s.service("ALMotion")
    m.setStiffnesses(["RShoulderPitch"], [1.0])
    start = angle(m, "RShoulderPitch")
    steps0 = inspect.state()["steps"]
    m.setAngles("RShoulderPitch", start - 1.0, 0.1)  # 0.1 × 8.268 rad/s
    wait_cycles(inspect, 50)
    moved = start - angle(m, "RShoulderPitch")
    cycles = inspect.state()["steps"] - steps0
    assert 0.1 < moved <= 0.1 * 8.268 * CYCLE_S * cycles + 1e-6
    wait_for(lambda: abs(angle(m, "RShoulderPitch") - (start - 1.0)) < 1e-4, timeout=5,
             what="target reached")


def test_memory_serves_the_documented_device_keys(nao):
    s, _ = nao
    mem = s.service("ALMemory")
    values = mem.getListData(POSITION_KEYS + IMU_KEYS + [BATTERY_KEY])
    q = np.array(values[:robot.n_joints])
    knee = robot.index["LKneePitch"]
    assert q[knee] == pytest.approx(robot.crawl()[knee], abs=1e-3)
    # the battery model's charge (sim.battery_charge at start, drained by the base load)
    assert values[-1] == pytest.approx(Config().sim.battery_charge, abs=1e-3)
    assert values[robot.n_joints + 8] == pytest.approx(-9.81)
    health = dict(zip(KEYS, mem.getListData(KEYS)))  # every joint's, in one call
    knee_key = "Device/SubDeviceList/LKneePitch/Temperature/Sensor/"
    assert health[knee_key + "Value"] == pytest.approx(Config().sim.ambient_c)  # no load: cool
    assert health[knee_key + "Status"] == 0
    assert health["Device/SubDeviceList/Battery/Current/Sensor/Value"] < 0  # discharging
    assert mem.getData("RobotConfig/Body/BaseVersion") == "V5.0"
    with pytest.raises(RuntimeError, match="data not found"):
        mem.getData("Device/SubDeviceList/Nothing/Here")


def test_dcm_applies_a_timed_alias_command_at_its_time_not_before(nao):
    s, _ = nao
    dcm, m = s.service("DCM"), s.service("ALMotion")
    dcm.createAlias(["t_head", ["Device/SubDeviceList/HeadYaw/Position/Actuator/Value",
                                "Device/SubDeviceList/HeadYaw/Hardness/Actuator/Value"]])
    m.setStiffnesses("HeadYaw", 0.0)
    start = angle(m, "HeadYaw")
    t = dcm.getTime(400)
    dcm.setAlias(["t_head", "ClearAfter", "time-separate", 0, [t], [[start + 0.4], [1.0]]])
    assert m.getStiffnesses("HeadYaw")[0] == 0.0  # scheduled, not applied yet
    wait_for(lambda: dcm.getTime(0) >= t + 50, what="the command's time")
    assert m.getStiffnesses("HeadYaw")[0] == 1.0
    wait_for(lambda: abs(angle(m, "HeadYaw") - (start + 0.4)) < 1e-4, timeout=3, what="moved")


def test_clear_after_drops_later_commands_of_the_same_keys(nao):
    s, _ = nao
    dcm, m = s.service("DCM"), s.service("ALMotion")
    dcm.createAlias(["t_yaw", ["Device/SubDeviceList/LWristYaw/Position/Actuator/Value"]])
    m.setStiffnesses("LWristYaw", 1.0)
    now = dcm.getTime(0)
    dcm.setAlias(["t_yaw", "Merge", "time-separate", 0, [now + 300], [[0.8]]])
    dcm.setAlias(["t_yaw", "ClearAfter", "time-separate", 0, [now + 100], [[-0.3]]])
    wait_for(lambda: dcm.getTime(0) > now + 600, what="both times")
    wait_for(lambda: abs(angle(m, "LWristYaw") + 0.3) < 1e-4, timeout=3, what="-0.3 reached")


def test_unknown_names_and_bad_values_are_refused_like_naoqi(nao):
    s, _ = nao
    m = s.service("ALMotion")
    with pytest.raises(RuntimeError, match="unknown joint"):
        m.setAngles(["LNoseYaw"], [0.1], 0.5)
    with pytest.raises(RuntimeError, match="fractionMaxSpeed"):
        m.setAngles(["HeadYaw"], [0.1], 0.0)
    with pytest.raises(RuntimeError, match="expected one finite number or 2"):
        m.setStiffnesses(["HeadYaw", "HeadPitch"], [1.0, 1.0, 1.0])


def test_naoqi_2_8_has_no_dcm_and_refreshes_device_keys_at_2_hz():
    proc = vn.Process(free_port(), "2.8.6.23").start()
    s = qi.Session()
    try:
        s.connect(proc.url)
        names = {x["name"] for x in s.services()}
        assert "DCM" not in names and {"ALMotion", "ALMemory"} <= names
        m, mem = s.service("ALMotion"), s.service("ALMemory")
        assert mem.getData("RobotConfig/Body/BaseVersion") == "V6.0"
        key = "Device/SubDeviceList/HeadYaw/Position/Sensor/Value"
        m.setStiffnesses("HeadYaw", 1.0)
        m.setAngles("HeadYaw", angle(m, "HeadYaw") + 2.0, 0.05)  # slow: ~5 s of motion
        motion, memory = set(), set()
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            motion.add(angle(m, "HeadYaw"))
            memory.add(mem.getData(key))
        assert len(memory) <= 2 < len(motion)  # 0.3 s spans at most one 2 Hz refresh
    finally:
        s.close()
        proc.stop()
