"""The virtual NAOqi's robot (bridges/naoqi/virtual.py serves it): NAOqi's joint-name and value
arguments, the call recorder, the joint model (kinematic, or the PyBullet NAO) with its heat and
battery model, and the ALMemory values it answers.
"""

from __future__ import annotations

import collections
import threading
import time

import numpy as np

from bridges.naoqi.backends import version_tuple
from crawld.robots import NAO as robot

CYCLE_S = 0.01  # the DCM's 10 ms cycle
MIN_PAUSE_S = 0.003
V6_MEMORY_PERIOD_S = 0.5  # NAOqi 2.8: ALMemory Device/ keys refresh at 2 Hz
DEV = "Device/SubDeviceList/"
L_HYP, R_HYP = robot.index["LHipYawPitch"], robot.index["RHipYawPitch"]
IMU_KEYS = [f"{k}{a}/Sensor/Value" for k in ("Angle", "Gyroscope", "Accelerometer") for a in "XYZ"]


_PARTS = {"Arm": ("Shoulder", "Elbow", "Wrist", "Hand"), "Leg": ("Hip", "Knee", "Ankle")}
CHAINS = {"Head": [n for n in robot.names if n.startswith("Head")],
          **{s + k: [n for n in robot.names if n[0] == s and n[1:].startswith(_PARTS[k])]
             for s in "LR" for k in ("Arm", "Leg")}}


def resolve(names) -> list[int]:
    """Joint indices for NAOqi's name argument: "Body", a chain, a joint, or a list of those."""
    out: list[int] = []
    for n in [names] if isinstance(names, str) else list(names):
        if n in ("Body", "JointActuators", "Joints"):
            out.extend(range(robot.n_joints))
        elif n in CHAINS:
            out.extend(robot.index[j] for j in CHAINS[n])
        elif n in robot.index:
            out.append(robot.index[n])
        else:
            raise RuntimeError(f"ALMotion: unknown joint or chain name {n!r}")
    return out


def spread(values, n: int, what: str) -> np.ndarray:
    """NAOqi's value argument: one number for all joints, or one per joint."""
    if isinstance(values, (int, float)):
        return np.full(n, float(values))
    v = np.asarray(list(values), dtype=float)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise RuntimeError(f"{what}: expected one finite number or {n}, got {list(values)!r}")
    return v


class Recorder:
    """Bounded call log: (seq, CLOCK_MONOTONIC s, method, arguments)."""

    def __init__(self, size: int = 100_000):
        self.log: collections.deque = collections.deque(maxlen=size)
        self.counts: collections.Counter = collections.Counter()
        self.seq = 0
        self.lock = threading.Lock()

    def add(self, method: str, **args) -> None:
        with self.lock:
            self.seq += 1
            self.counts[method] += 1
            self.log.append((self.seq, time.monotonic(), method, args))

    def since(self, seq: int, limit: int = 20_000) -> list:
        with self.lock:
            return [list(e) for e in self.log if e[0] > seq][:limit]


class Body:
    """Joint state behind the services. Joints with stiffness 0 follow their sensor (their
    command is the measured angle, as ALMotion does), stiff joints move toward the target."""

    def __init__(self, physics: bool, cfg=None):
        self.lock = threading.Lock()
        self.world = None
        self.q = robot.crawl()
        self.stiffness = np.zeros(robot.n_joints)
        if physics:
            from bridges.sim.pybullet_world import SimWorld
            from crawld.config import Config

            self.world = SimWorld(cfg or Config(), seed=0)
            self.q = self.world.sensors().q
            self.stiffness = np.ones(robot.n_joints)  # woken up in the crawl posture
        self.target = self.q.copy()
        self.speed = robot.velocity * 0.1
        self.imu = np.zeros(9)  # AngleX..Z, GyroscopeX..Z, AccelerometerX..Z
        self.imu[8] = -9.81
        self.battery = 0.9
        # health: the sim's heat and battery models (crawld/core/thermal.py, config sim.*); with
        # physics the world's, from its joint torques; kinematic, the model of its own, driven
        # by `load`: the torque a stiff joint holds, a fraction of its rated torque (--load)
        self.load = np.zeros(robot.n_joints)
        self.thermal = None if physics else kinematic_thermal(cfg)
        self.temperature = np.full(robot.n_joints, 35.0)
        self.current = np.zeros(robot.n_joints)
        self.status = np.zeros(robot.n_joints)
        self.battery_current, self.battery_temperature = -1.0, 30.0
        if self.thermal is not None:
            self._heat(0.0)
        self.schedule: list[tuple[int, str, int, float]] = []  # DCM: (t_ms, kind, joint, v)
        self.steps = 0  # model cycles so far (tests wait on it)

    def set_targets(self, idx: list[int], q: np.ndarray, fraction: float) -> None:
        with self.lock:
            self.target[idx] = np.clip(q, robot.lower[idx], robot.upper[idx])
            self.target[R_HYP] = self.target[L_HYP]  # one motor for both HipYawPitch
            self.speed[idx] = robot.velocity[idx] * fraction

    def set_stiffness(self, idx: list[int], s: np.ndarray) -> None:
        with self.lock:
            self.stiffness[idx] = np.clip(s, 0.0, 1.0)
            self.stiffness[R_HYP] = self.stiffness[L_HYP]

    def step(self, dt: float, now_ms: int) -> None:
        with self.lock:
            self.steps += 1
            due = [e for e in self.schedule if e[0] <= now_ms]
            if due:
                self.schedule = [e for e in self.schedule if e[0] > now_ms]
                for _, kind, j, v in sorted(due):
                    if kind == "pos":
                        self.target[j], self.speed[j] = v, robot.velocity[j]
                    else:
                        self.stiffness[j] = min(1.0, max(0.0, v))
                self.target[R_HYP] = self.target[L_HYP]
                self.stiffness[R_HYP] = self.stiffness[L_HYP]
            limp = self.stiffness <= 0.0
            self.target[limp] = self.q[limp]
            if self.world is not None:
                self.world.apply(self.target, self.stiffness, None)
                self.world.step(dt)
                s = self.world.sensors()
                self.q = s.q
                self.imu = np.concatenate([s.imu_angle, s.gyro, s.acc])
                self.battery, self.temperature = s.battery, s.temperature
                self.current, self.status = s.current, s.temp_status
                self.battery_current = s.battery_current
                self.battery_temperature = s.battery_temperature
            else:
                step = self.speed * dt
                q0, self.q = self.q, self.q + np.clip(self.target - self.q, -step, step)
                self._heat(dt, (self.q - q0) / dt)

    def _heat(self, dt: float, dq=None) -> None:
        """The kinematic model's heat: each stiff joint holds load × its rated torque."""
        th = self.thermal
        th.step(dt, self.load * robot.effort * self.stiffness,
                np.zeros(robot.n_joints) if dq is None else dq)
        self.temperature, self.current = th.temperature.copy(), th.current.copy()
        self.status, self.battery = th.status().astype(float), th.charge
        self.battery_current = th.battery_current()

    def snapshot(self) -> dict:
        with self.lock:
            return {"q": self.q.copy(), "target": self.target.copy(),
                    "stiffness": self.stiffness.copy(), "imu": self.imu.copy(),
                    "battery": self.battery, "temperature": self.temperature,
                    "current": self.current, "status": self.status,
                    "battery_current": self.battery_current,
                    "battery_temperature": self.battery_temperature}


def kinematic_thermal(cfg):
    """The kinematic body's heat and battery model, from config sim.* as the sim worlds'."""
    from crawld.config import Config
    from crawld.core.thermal import from_sim

    return from_sim((cfg or Config()).sim, robot.names, robot.effort)


# Battery/Charge/Sensor/Status of a robot on its battery (bridges.naoqi.health: the bits)
DISCHARGING = 1 << 5


def memory_value(snap: dict, key: str, version: str):
    """An ALMemory value from a model snapshot, or KeyError for keys NAOqi would not have."""
    if key == "RobotConfig/Body/BaseVersion":
        return "V6.0" if version_tuple(version) >= (2, 8) else "V5.0"
    if key == "RobotConfig/Body/Type":
        return "NAO"
    if not key.startswith(DEV):
        raise KeyError(key)
    dev, _, rest = key[len(DEV):].partition("/")
    if dev in robot.index:
        j = robot.index[dev]
        values = {"Position/Sensor/Value": snap["q"][j],
                  "Position/Actuator/Value": snap["target"][j],
                  "Hardness/Actuator/Value": snap["stiffness"][j],
                  "Temperature/Sensor/Value": snap["temperature"][j],
                  "Temperature/Sensor/Status": snap["status"][j],
                  "ElectricCurrent/Sensor/Value": snap["current"][j]}
        if rest in values:
            return float(values[rest])
    if dev == "InertialSensor" and rest in IMU_KEYS:
        return float(snap["imu"][IMU_KEYS.index(rest)])
    battery = {"Charge": "battery", "Current": "battery_current",
               "Temperature": "battery_temperature"}
    if dev == "Battery" and rest.endswith("/Sensor/Value") and rest.split("/")[0] in battery:
        return float(snap[battery[rest.split("/")[0]]])
    if dev == "Battery" and rest == "Charge/Sensor/Status":
        return float(DISCHARGING)  # the model only discharges: bit 5, not the charge flag (7)
    raise KeyError(key)
