"""LoLA frames carry each joint's temperature, current and status and the battery: read into
Body order, a bad reading passed on for the daemon to refuse, never dropping the frame."""

import math

import numpy as np

from bridges.lola.frames import JOINTS, parse_frame
from crawld.link.protocol import BAD_STATUS
from bridges.lola.virtual import sensor_map
from crawld.robots import NAO


def frame(**changes):
    m = sensor_map(np.array([NAO.crawl()[NAO.index[n]] for n in JOINTS]), np.ones(len(JOINTS)))
    for key, (i, v) in changes.items():
        m[key][i] = v
    return parse_frame(m, 1.0)


def test_temperature_current_and_status_come_in_body_order_with_the_battery():
    knee = JOINTS.index("LKneePitch")
    f = frame(Temperature=(knee, 61.5), Current=(knee, 0.8), Status=(knee, 2))
    b = NAO.index["LKneePitch"]
    assert (f["temperature"][b], f["current"][b], f["status"][b]) == (61.5, 0.8, 2)
    # one motor drives both HipYawPitch joints: the right one reports the left one's
    assert f["temperature"][NAO.index["RHipYawPitch"]] == f["temperature"][NAO.index["LHipYawPitch"]]
    assert (f["battery"], f["battery_current"], f["battery_temperature"]) == (0.9, -1.0, 30.0)


def test_a_nan_temperature_or_a_status_of_7_is_passed_on_as_bad_not_as_cool():
    f = frame(Temperature=(0, float("nan")), Status=(1, 7))
    assert math.isnan(f["temperature"][NAO.index[JOINTS[0]]])
    assert f["status"][NAO.index[JOINTS[1]]] == BAD_STATUS  # the daemon refuses and counts it
