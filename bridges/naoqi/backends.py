"""The NAOqi side of `crawld bridge naoqi`: a libqi connection (with NAOqi 2.9 credentials),
the NAOqi version, the backend choice, and the two backends.

almotion (any NAOqi 2.x): ALMotion.setAngles / setStiffnesses out; ALMotion.getAngles(names,
True) and getStiffnesses in, IMU and battery through ALMemory.getListData.
dcm (NAO V5, NAOqi < 2.8): two DCM aliases (positions, hardness) created once; each command is a
setAlias "ClearAfter" timed dcm_delay_ms after the robot's DCM time (NAOqi documents that a
command must reach the DCM at least one 10 ms cycle ahead); sensors through ALMemory.
"""

from __future__ import annotations

import logging
import re
import time
from dataclasses import dataclass

import numpy as np
import qi

from bridges.common import backoff_s  # noqa: F401  (nb.backoff_s)
from crawld.robots import NAO as robot
from crawld.config import NaoqiConfig

log = logging.getLogger("crawld.bridge.naoqi")

DEV = "Device/SubDeviceList/"
IMU_KEYS = [f"{DEV}InertialSensor/{k}{a}/Sensor/Value"
            for k in ("Angle", "Gyroscope", "Accelerometer") for a in "XYZ"]
BATTERY_KEY = DEV + "Battery/Charge/Sensor/Value"
POSITION_KEYS = [f"{DEV}{n}/Position/Sensor/Value" for n in robot.names]
HARDNESS_KEYS = [f"{DEV}{n}/Hardness/Actuator/Value" for n in robot.names]
# The DCM has no RHipYawPitch actuator: one motor drives both sides, through LHipYawPitch.
DCM_JOINTS = [i for i, n in enumerate(robot.names) if n != "RHipYawPitch"]
POSITION_ALIAS, HARDNESS_ALIAS = "crawld_position", "crawld_hardness"
DCM_MIN_VERSION = (2, 8)  # NAOqi 2.8 (NAO V6) removed DCM set/setAlias


def version_tuple(text: str) -> tuple[int, ...]:
    """(2, 1, 4, 13) from "2.1.4.13"; () when no version can be read."""
    m = re.match(r"\s*(\d+(?:\.\d+)*)", text or "")
    return tuple(int(p) for p in m.group(1).split(".")) if m else ()


def choose_backend(requested: str, version: str, has_dcm: bool) -> str:
    """auto: the DCM on NAOqi < 2.8 when the robot offers it, ALMotion otherwise."""
    if requested == "dcm" and not has_dcm:
        raise ConnectionError(f"naoqi.backend = 'dcm' but NAOqi {version or '?'} has no DCM "
                              "service (removed in 2.8 / NAO V6): use 'almotion' or 'auto'")
    if requested != "auto":
        return requested
    v = version_tuple(version)
    return "dcm" if has_dcm and v and v < DCM_MIN_VERSION else "almotion"


class _Authenticator:
    """What libqi asks of a client authenticator (NAOqi 2.9: user + password as token)."""

    def __init__(self, user: str, password: str):
        self.user, self.password = user, password

    def initialAuthData(self):
        return {"user": self.user, "token": self.password}


class _AuthenticatorFactory:
    def __init__(self, user: str, password: str):
        self.user, self.password = user, password

    def newAuthenticator(self):
        return _Authenticator(self.user, self.password)


def _vector(values, n: int, what: str) -> np.ndarray:
    """n finite numbers from a NAOqi answer, or RuntimeError (an unusable robot reading)."""
    try:
        v = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        v = None
    if v is None or v.shape != (n,) or not np.all(np.isfinite(v)):
        raise RuntimeError(f"NAOqi answered {what} with {values!r}: expected {n} finite numbers")
    return v


@dataclass
class Reading:
    q: np.ndarray
    stiffness: np.ndarray
    imu: np.ndarray  # AngleX..Z, GyroscopeX..Z, AccelerometerX..Z
    battery: float
    robot_time: float  # s: DCM time (dcm), else bridge monotonic


class Naoqi:
    """One connected NAOqi: a qi.Session, its services, calls with a deadline."""

    def __init__(self, url: str, user: str, password: str, timeout_ms: float):
        self.url, self.timeout_ms = url, int(timeout_ms)
        self.session = qi.Session()
        if user:
            self.session.setClientAuthenticatorFactory(_AuthenticatorFactory(user, password))
        try:
            self.session.connect(url, _async=True).value(self.timeout_ms)
            self.names = {s["name"] for s in self.session.services()}
            self._proxies: dict = {}
            self.version = self._version()
        except Exception:
            self.close()
            raise

    def has(self, service: str) -> bool:
        return service in self.names

    def service(self, name: str):
        if name not in self._proxies:
            self._proxies[name] = self.session.service(name, _async=True).value(self.timeout_ms)
        return self._proxies[name]

    def call(self, service: str, method: str, *args):
        """Blocking call with the configured deadline (RuntimeError on timeout or error)."""
        return self.start(service, method, *args).value(self.timeout_ms)

    def start(self, service: str, method: str, *args):
        """Asynchronous call: a qi.Future."""
        return getattr(self.service(service), method)(*args, _async=True)

    def wait(self, future):
        return future.value(self.timeout_ms)

    def _version(self) -> str:
        if self.has("ALSystem"):
            return str(self.call("ALSystem", "systemVersion"))
        return str(self.call("ALMemory", "version"))  # every ALModule reports NAOqi's version

    def close(self) -> None:
        try:
            self.session.close()
        except Exception:
            pass


class Backend:
    """read() → Reading; send_* never block on the robot longer than the call deadline."""

    name = ""

    def __init__(self, nao: Naoqi, cfg: NaoqiConfig):
        self.nao, self.cfg = nao, cfg
        self._pending: list = []

    def check(self) -> None:
        """Raise the error of an earlier asynchronous send, if one failed."""
        still = []
        for f in self._pending:
            if not f.isFinished():
                still.append(f)
            elif f.hasError(0):
                self._pending = []
                raise RuntimeError(f.error(0))
        self._pending = still
        if len(still) > 10:
            raise TimeoutError("NAOqi is not answering motion calls (10 pending)")

    def _memory(self, keys: list[str]):
        return self.nao.start("ALMemory", "getListData", keys)


class ALMotionBackend(Backend):
    name = "almotion"
    NAMES = list(robot.names)

    def __init__(self, nao: Naoqi, cfg: NaoqiConfig):
        super().__init__(nao, cfg)
        self.t0 = time.monotonic()

    def read(self) -> Reading:
        n = self.nao
        angles = n.start("ALMotion", "getAngles", self.NAMES, True)
        stiff = n.start("ALMotion", "getStiffnesses", self.NAMES)
        mem = self._memory(IMU_KEYS + [BATTERY_KEY])
        m = _vector(n.wait(mem), 10, "ALMemory.getListData(IMU, battery)")
        k = robot.n_joints
        return Reading(q=_vector(n.wait(angles), k, "ALMotion.getAngles"),
                       stiffness=_vector(n.wait(stiff), k, "ALMotion.getStiffnesses"),
                       imu=m[:9], battery=float(m[9]), robot_time=time.monotonic() - self.t0)

    def send_positions(self, q: np.ndarray, fraction: float) -> None:
        self._pending.append(self.nao.start("ALMotion", "setAngles", self.NAMES, q.tolist(),
                                            float(fraction)))

    def send_stiffness(self, s: np.ndarray) -> None:
        self.nao.call("ALMotion", "setStiffnesses", self.NAMES, s.tolist())


class DcmBackend(Backend):
    name = "dcm"

    def __init__(self, nao: Naoqi, cfg: NaoqiConfig):
        super().__init__(nao, cfg)
        names = [robot.names[i] for i in DCM_JOINTS]
        nao.call("DCM", "createAlias", [POSITION_ALIAS, [f"{DEV}{j}/Position/Actuator/Value"
                                                         for j in names]])
        nao.call("DCM", "createAlias", [HARDNESS_ALIAS, [f"{DEV}{j}/Hardness/Actuator/Value"
                                                         for j in names]])
        self._dcm_ms = 0  # DCM time at the last read, and when (monotonic) it was read
        self._read_at = time.monotonic()
        self._q = None
        self._preset = True  # positions to be pinned to the sensors before stiffness rises

    def read(self) -> Reading:
        n = self.nao
        asked = time.monotonic()  # the DCM read its clock after this: later targets, not earlier
        t = n.start("DCM", "getTime", 0)
        mem = self._memory(POSITION_KEYS + HARDNESS_KEYS + IMU_KEYS + [BATTERY_KEY])
        k = robot.n_joints
        m = _vector(n.wait(mem), 2 * k + 10, "ALMemory.getListData(joints, IMU, battery)")
        self._dcm_ms, self._read_at = int(n.wait(t)), asked
        self._q = m[:k]
        return Reading(q=self._q.copy(), stiffness=m[k:2 * k], imu=m[2 * k:2 * k + 9],
                       battery=float(m[2 * k + 9]), robot_time=self._dcm_ms / 1000.0)

    def _when(self) -> int:
        """DCM time dcm_delay_ms from now (at least one 10 ms DCM cycle ahead)."""
        since = (time.monotonic() - self._read_at) * 1000.0
        return int(self._dcm_ms + since + max(10.0, self.cfg.dcm_delay_ms))

    def _set(self, alias: str, values: np.ndarray):
        return self.nao.start("DCM", "setAlias", [alias, "ClearAfter", "time-separate", 0,
                                                  [self._when()],
                                                  [[float(values[i])] for i in DCM_JOINTS]])

    def send_positions(self, q: np.ndarray, fraction: float) -> None:
        self._preset = False
        self._pending.append(self._set(POSITION_ALIAS, q))

    def send_stiffness(self, s: np.ndarray) -> None:
        # The DCM keeps its last position command; pin it to the sensors before stiffness
        # rises so the joints do not jump back to an old command.
        if self._preset and self._q is not None and s.max() > 0:
            self.nao.wait(self._set(POSITION_ALIAS, self._q))
            self._preset = False
        if s.max() <= 0:
            self._preset = True
        self.nao.wait(self._set(HARDNESS_ALIAS, s))


BACKENDS = {"almotion": ALMotionBackend, "dcm": DcmBackend}


def open_backend(nao: Naoqi, cfg: NaoqiConfig) -> Backend:
    return BACKENDS[choose_backend(cfg.backend, nao.version, nao.has("DCM"))](nao, cfg)


def take_over(nao: Naoqi, cfg: NaoqiConfig, restore: dict) -> list[str]:
    """Disable Autonomous Life / the fall manager if (and only if) the config says so,
    remembering in `restore` what to put back on exit. Returns what NAOqi refused (a robot
    whose settings forbid disabling the fall manager still gets a bridge, and a report)."""
    refused = []
    if cfg.manage_autonomous_life and nao.has("ALAutonomousLife"):
        try:
            state = nao.call("ALAutonomousLife", "getState")
            if state != "disabled":
                nao.call("ALAutonomousLife", "setState", "disabled")
                restore.setdefault("autonomous_life", state)
                log.info("Autonomous Life %s → disabled (restored on exit)", state)
        except RuntimeError as e:
            refused.append(f"naoqi.manage_autonomous_life: NAOqi refused: {e}")
    if cfg.disable_fall_manager:
        try:
            if nao.call("ALMotion", "getFallManagerEnabled"):
                nao.call("ALMotion", "setFallManagerEnabled", False)
                restore.setdefault("fall_manager", True)
                log.info("fall manager disabled (re-enabled on exit)")
        except RuntimeError as e:
            refused.append(f"naoqi.disable_fall_manager: NAOqi refused: {e}")
    return refused


def give_back(nao: Naoqi, restore: dict) -> None:
    if restore.get("fall_manager"):
        nao.call("ALMotion", "setFallManagerEnabled", True)
        log.info("fall manager re-enabled")
    if "autonomous_life" in restore:
        nao.call("ALAutonomousLife", "setState", restore["autonomous_life"])
        log.info("Autonomous Life restored to %s", restore["autonomous_life"])
