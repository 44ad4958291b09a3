"""What the daemon's status says of the last sensor sample: only what the backend has."""

from crawld import config
from crawld.daemon.service import Daemon
from crawld.link import protocol
from crawld.link.zsession import open_session

from .conftest import endpoint, sensor_bytes, wait_for

KEYS = protocol.keys("st")


def test_status_battery_and_charging_are_null_for_a_backend_without_them_and_read_with():
    ep = endpoint()
    dsess, bsess = open_session([ep]), open_session([], [ep])
    d = Daemon(config.Config(), dsess, "st")
    pub = bsess.declare_publisher(KEYS["sensors"])
    try:
        wait_for(lambda: (pub.put(sensor_bytes(1)), d.status()["sensors"])[1], 20, every=0.05,
                 what="a sample in status")
        assert d.status()["sensors"]["battery"] is None  # HAS_BATTERY unset: unknown, not 1.0
        assert d.status()["sensors"]["charging"] is None  # HAS_CHARGING unset: unknown, not no
        pub.put(sensor_bytes(2, battery=0.8, charging=True,
                             has=protocol.HAS_BATTERY | protocol.HAS_CHARGING))
        wait_for(lambda: d.status()["sensors"]["seq"] == 2, 5, what="the second sample")
        assert d.status()["sensors"]["battery"] == 0.8
        assert d.status()["sensors"]["charging"] is True
    finally:
        d.close()
        bsess.close()
        dsess.close()
