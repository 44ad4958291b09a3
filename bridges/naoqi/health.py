"""The NAO's health through NAOqi, off the command path: per joint temperature, its status and
the motor current, and the battery's current and temperature, in ONE batched
ALMemory.getListData every PERIOD_S (4 Hz; NAO V6 refreshes these keys at 2 Hz).

The read is an asynchronous qi future started from the bridge loop and only looked at when it
has finished: the loop never waits for it, so a slow ALMemory never delays a command. Values are
passed on as read for the daemon's protection to judge (crawld/core/protect.py, the same checks
as for LoLA's frames): a value that is no number is NaN, a status outside 0..3 BAD_STATUS, so
it is refused and counted there, never taken as cool. A reading older than STALE_S (NAOqi no
longer answering these keys) clears the sample's health bits: unknown, not the last value.

The charging flag is bit 7 ("Charge Flag") of Battery/Charge/Sensor/Status, a bit field whose
bits Aldebaran's own ROS driver names (naoqi_driver, diagnostics.cpp: 5 discharging, 6 full
charge, 7 charge flag, 15 power supply present). A status that is not a whole number in
0..0xFFFF leaves HAS_CHARGING clear for that reading: unknown, never a guess.
"""

from __future__ import annotations

import math

from crawld.link.protocol import readings, status_codes
from crawld.link import protocol
from crawld.robots import NAO as robot

DEV = "Device/SubDeviceList/"
PERIOD_S = 0.25
STALE_S = 3.0
N = robot.n_joints
# one motor drives both HipYawPitch joints (the DCM has no RHipYawPitch device): the right one
# reports the left one's values
_DEVICE = ["LHipYawPitch" if n == "RHipYawPitch" else n for n in robot.names]
KEYS = ([f"{DEV}{j}/Temperature/Sensor/Value" for j in _DEVICE]
        + [f"{DEV}{j}/Temperature/Sensor/Status" for j in _DEVICE]
        + [f"{DEV}{j}/ElectricCurrent/Sensor/Value" for j in _DEVICE]
        + [f"{DEV}Battery/{k}/Sensor/Value" for k in ("Current", "Temperature")]
        + [f"{DEV}Battery/Charge/Sensor/Status"])
CHARGE_FLAG = 1 << 7  # of Battery/Charge/Sensor/Status
# the charge is not here: the control read has it (bridges.naoqi.backends, with the IMU), checked finite
HAS = (protocol.HAS_TEMPERATURE | protocol.HAS_TEMP_STATUS | protocol.HAS_CURRENT
       | protocol.HAS_BATTERY_CURRENT | protocol.HAS_BATTERY_TEMPERATURE)


def parse(values) -> dict:
    """getListData's answer for KEYS → the sample's health fields (Body order) and, under
    "has", the HAS_* bits they fill; ValueError when the answer is not one value per key (then
    nothing of it is used)."""
    if not isinstance(values, (list, tuple)) or len(values) != len(KEYS):
        got = len(values) if isinstance(values, (list, tuple)) else type(values).__name__
        raise ValueError(f"ALMemory.getListData(health): expected {len(KEYS)} values, got {got}")
    temp, status, current = values[:N], values[N:2 * N], values[2 * N:3 * N]
    b_current, b_temp = readings(values[3 * N:3 * N + 2])
    out = {"temperature": readings(temp), "temp_status": status_codes(status),
           "current": readings(current), "battery_current": float(b_current),
           "battery_temperature": float(b_temp), "has": HAS}
    bits = values[3 * N + 2]
    if (isinstance(bits, (int, float)) and not isinstance(bits, bool) and math.isfinite(bits)
            and bits == int(bits) and 0 <= bits <= 0xFFFF):
        out["charging"], out["has"] = bool(int(bits) & CHARGE_FLAG), HAS | protocol.HAS_CHARGING
    return out


class HealthReader:
    """One outstanding getListData at a time; poll() from the bridge loop, never blocking."""

    def __init__(self, nao):
        self.nao = nao
        self.future = None
        self.due = 0.0
        self.fields: dict | None = None
        self.at = -math.inf  # monotonic time of the last good answer
        self.reads = self.errors = 0
        self.last_error = ""

    def poll(self, now: float) -> None:
        f = self.future
        if f is not None and f.isFinished():
            self.future = None
            try:
                if f.hasError(0):
                    raise RuntimeError(f.error(0))
                self.fields, self.at = parse(f.value(0)), now
                self.reads += 1
            except (RuntimeError, ValueError) as e:  # counted, shown; the loop goes on
                self.errors += 1
                self.last_error = str(e)[:300]
        if self.future is None and now >= self.due:
            self.due = now + PERIOD_S
            self.future = self.nao.start("ALMemory", "getListData", KEYS)

    def sample_fields(self, now: float) -> tuple[dict, int]:
        """(the health fields for a protocol.Sensor, their HAS_* bits): nothing when no fresh
        reading."""
        if self.fields is None or now - self.at > STALE_S:
            return {}, 0
        fields = dict(self.fields)
        return fields, fields.pop("has")

    def status(self, now: float) -> dict:
        age = now - self.at
        return {"reads": self.reads, "errors": self.errors, "last_error": self.last_error,
                "age_s": None if not math.isfinite(age) else round(age, 3),
                "period_s": PERIOD_S}

