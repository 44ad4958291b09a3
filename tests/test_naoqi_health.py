"""The NAOqi bridge's health read against a real libqi session to the virtual NAOqi: every
joint's temperature, status and current and the battery in one getListData, passed on as read,
so that a NaN temperature or a status of 7 reaches the protection as bad (refused and counted),
never as cool, and a joint with no reading is unknown."""

import math

import numpy as np
import pytest
import qi

from bridges.naoqi import backends as nb
from bridges.naoqi import virtual_client as vn
from bridges.naoqi.health import DEV, KEYS, HealthReader, parse
from crawld.config import Config
from crawld.core.protect import Protection
from crawld.link.protocol import BAD_STATUS, STATUS_UNKNOWN
from crawld.link import protocol
from crawld.link.zsession import free_port
from crawld.robots import NAO as robot

from .conftest import wait_for

qi.logging.setFilters("-qi.path.sdklayout")
KNEE = robot.index["LKneePitch"]


def test_a_nan_temperature_a_status_of_7_and_a_missing_value_are_bad_or_unknown_not_cool():
    values = ([40.0] * robot.n_joints + [0] * robot.n_joints + [0.2] * robot.n_joints
              + [-1.0, 30.0, 32.0])
    values[KNEE] = math.nan
    values[robot.n_joints + KNEE] = 7
    values[robot.index["HeadYaw"]] = None  # NAOqi has no value for the key
    values[robot.n_joints + robot.index["HeadYaw"]] = None
    f = parse(values)
    assert math.isnan(f["temperature"][KNEE]) and math.isnan(f["temperature"][0])
    assert f["temp_status"][KNEE] == BAD_STATUS and f["temp_status"][0] == STATUS_UNKNOWN
    assert f["battery_current"] == -1.0 and f["battery_temperature"] == 30.0
    assert f["charging"] is False and f["has"] & protocol.HAS_CHARGING  # bit 5: discharging
    with pytest.raises(ValueError, match="expected"):
        parse(values[:-1])  # not one value per key: nothing of it is used
    # the protection refuses and counts the knee's two bad values; the unknown head is no count
    p = Protection(Config().protect, robot.names)
    n = robot.n_joints
    s = protocol.Sensor(seq=1, stamp_ns=0, sim_time=1.0, ack=0, q=np.zeros(n), dq=np.zeros(n),
                        stiffness=np.zeros(n), imu_angle=np.zeros(3), gyro=np.zeros(3),
                        acc=np.zeros(3), has=protocol.HAS_TEMPERATURE | protocol.HAS_TEMP_STATUS,
                        temperature=f["temperature"], temp_status=f["temp_status"])
    p.update(s, "idle", False)
    assert p.refused == 3  # NaN knee, NaN (None) head temperature, status 7
    assert math.isnan(p.temperature[KNEE])  # unknown, not 0 °C


@pytest.mark.parametrize("bits, charging", [(0x80, True), (0x80 | 0x8000, True), (0x20, False),
                                            (0.0, False), (math.nan, None), (None, None),
                                            (-1.0, None), (1.5, None), (0x10000, None),
                                            ("128", None), (True, None)])
def test_charging_is_bit_7_of_the_battery_status_and_unknown_unless_a_whole_16_bit_number(
        bits, charging):
    values = [40.0] * robot.n_joints + [0] * robot.n_joints + [0.2] * robot.n_joints + [0, 30, bits]
    f = parse(values)
    assert f.get("charging") is charging
    assert bool(f["has"] & protocol.HAS_CHARGING) is (charging is not None)


@pytest.fixture
def nao():
    p = vn.Process(free_port(), "2.8.6.23", loads=["LKneePitch=0.5"]).start()
    inspect = vn.Inspector(p.url)
    conn = nb.Naoqi(p.url, "", "", 2000)
    yield conn, inspect
    conn.close()
    inspect.close()
    p.stop()


def test_one_batched_read_brings_the_model_and_an_overridden_bad_value_through(nao):
    conn, inspect = nao
    reader = HealthReader(conn)

    def fresh(now=[0.0]):
        now[0] += 1.0  # a new read each call: PERIOD_S has passed
        reader.poll(now[0])
        fields, has = reader.sample_fields(now[0])
        return fields if has else None

    f = wait_for(fresh, timeout=10, every=0.05, what="a health reading")
    assert f["temperature"][KNEE] == pytest.approx(Config().sim.ambient_c, abs=1.0)
    assert (f["temp_status"] == 0).all()
    assert reader.sample_fields(reader.at)[1] & protocol.HAS_CHARGING and f["charging"] is False
    inspect.override({f"{DEV}LKneePitch/Temperature/Sensor/Value": "nan",
                      f"{DEV}LKneePitch/Temperature/Sensor/Status": 7,
                      f"{DEV}Battery/Charge/Sensor/Status": 0x80 | 0x8000})  # on its charger
    f = wait_for(lambda: (g := fresh()) is not None and math.isnan(g["temperature"][KNEE]) and g,
                 timeout=10, every=0.05, what="the overridden values")
    assert f["temp_status"][KNEE] == BAD_STATUS and f["charging"] is True
    assert reader.errors == 0 and reader.reads >= 2
    assert len(KEYS) == 3 * robot.n_joints + 3  # all of it in one call
