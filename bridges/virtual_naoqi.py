"""A virtual NAOqi for tests and demos, served by a real libqi session (standalone service
directory, the way a robot's naoqi serves its modules).

    python -m bridges.virtual_naoqi --listen tcp://127.0.0.1:PORT [--naoqi 2.1.4.13] [--physics]

Services with NAOqi's documented method names and argument shapes: ALMotion, ALMemory,
ALSystem, ALAutonomousLife and, for NAOqi < 2.8 (NAO V5), DCM. Joints are a kinematic model
(each stiff joint moves toward its target at a capped speed; the IMU stays level) or, with
--physics, the PyBullet NAO of bridges.simworld. NAOqi ≥ 2.8 refreshes ALMemory Device keys at
only 2 Hz, as NAO V6 does. The extra service CrawldVirtual lets tests see what was received:
a call log with CLOCK_MONOTONIC timestamps, counters and the model state.
"""

from __future__ import annotations

import argparse
import collections
import json
import signal
import threading
import time

import numpy as np
import qi

from bridges.naoqi_backends import version_tuple
from crawld.robots import NAO as robot

CYCLE_S = 0.01  # the DCM's 10 ms cycle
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

    def __init__(self, physics: bool):
        self.lock = threading.Lock()
        self.world = None
        self.q = robot.crawl()
        self.stiffness = np.zeros(robot.n_joints)
        if physics:
            from bridges.simworld import SimWorld
            from crawld.config import Config

            self.world = SimWorld(Config(), seed=0)
            self.q = self.world.sensors().q
            self.stiffness = np.ones(robot.n_joints)  # woken up in the crawl posture
        self.target = self.q.copy()
        self.speed = robot.velocity * 0.1
        self.imu = np.zeros(9)  # AngleX..Z, GyroscopeX..Z, AccelerometerX..Z
        self.imu[8] = -9.81
        self.battery = 0.9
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
            else:
                step = self.speed * dt
                self.q = self.q + np.clip(self.target - self.q, -step, step)

    def snapshot(self) -> dict:
        with self.lock:
            return {"q": self.q.copy(), "target": self.target.copy(),
                    "stiffness": self.stiffness.copy(), "imu": self.imu.copy(),
                    "battery": self.battery}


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
                  "Temperature/Sensor/Value": 35.0,
                  "ElectricCurrent/Sensor/Value": 0.05 + 0.3 * snap["stiffness"][j]}
        if rest in values:
            return float(values[rest])
    if dev == "InertialSensor" and rest in IMU_KEYS:
        return float(snap["imu"][IMU_KEYS.index(rest)])
    if key == DEV + "Battery/Charge/Sensor/Value":
        return float(snap["battery"])
    raise KeyError(key)


class VirtualNao:
    """The model, the recorder and the clock shared by all services."""

    def __init__(self, version: str, physics: bool):
        self.version = version
        self.v6 = version_tuple(version) >= (2, 8)
        self.body = Body(physics)
        self.rec = Recorder()
        self.t0 = time.monotonic()
        self.fall_manager = True
        self.life = "solitary"
        self._memory = self.body.snapshot()
        self._memory_at = 0.0
        self.stop = threading.Event()

    def dcm_time(self, offset_ms: int = 0) -> int:
        return int((time.monotonic() - self.t0) * 1000) + 10_000 + int(offset_ms)

    def memory(self) -> dict:
        """What ALMemory serves: live before 2.8, refreshed at 2 Hz from 2.8 on (NAO V6)."""
        now = time.monotonic()
        if not self.v6 or now - self._memory_at >= V6_MEMORY_PERIOD_S:
            self._memory, self._memory_at = self.body.snapshot(), now
        return self._memory

    def run(self) -> None:
        deadline = time.monotonic()
        while not self.stop.is_set():
            self.body.step(CYCLE_S, self.dcm_time())
            deadline += CYCLE_S
            self.stop.wait(max(0.0, deadline - time.monotonic()))


class ALMotion:
    def __init__(self, nao: VirtualNao):
        self.nao, self.body = nao, nao.body

    @qi.bind(qi.Void, [qi.Dynamic, qi.Dynamic])
    def setStiffnesses(self, names, stiffnesses):
        idx = resolve(names)
        s = spread(stiffnesses, len(idx), "setStiffnesses")
        self.body.set_stiffness(idx, s)
        self.nao.rec.add("setStiffnesses", names=[robot.names[i] for i in idx], values=s.tolist())

    @qi.bind(qi.List(qi.Float), [qi.Dynamic])
    def getStiffnesses(self, names):
        return self.body.snapshot()["stiffness"][resolve(names)].tolist()

    @qi.bind(qi.Void, [qi.Dynamic, qi.Dynamic, qi.Float])
    def setAngles(self, names, angles, fractionMaxSpeed):
        if not 0 < fractionMaxSpeed <= 1:
            raise RuntimeError(f"setAngles: fractionMaxSpeed {fractionMaxSpeed} outside (0, 1]")
        idx = resolve(names)
        q = spread(angles, len(idx), "setAngles")
        self.body.set_targets(idx, q, fractionMaxSpeed)
        self.nao.rec.add("setAngles", names=[robot.names[i] for i in idx], angles=q.tolist(),
                         fraction=fractionMaxSpeed)

    @qi.bind(qi.List(qi.Float), [qi.Dynamic, qi.Bool])
    def getAngles(self, names, useSensors):
        snap = self.body.snapshot()
        return snap["q" if useSensors else "target"][resolve(names)].tolist()

    @qi.bind(qi.List(qi.String), [qi.String])
    def getBodyNames(self, name):
        return [robot.names[i] for i in resolve(name)]

    @qi.bind(qi.Void, [])
    def wakeUp(self):
        self.body.set_stiffness(list(range(robot.n_joints)), np.ones(robot.n_joints))
        self.nao.rec.add("wakeUp")

    @qi.bind(qi.Void, [])
    def rest(self):
        self.body.set_stiffness(list(range(robot.n_joints)), np.zeros(robot.n_joints))
        self.nao.rec.add("rest")

    @qi.bind(qi.Void, [qi.Bool])
    def setFallManagerEnabled(self, enable):
        self.nao.fall_manager = bool(enable)
        self.nao.rec.add("setFallManagerEnabled", enable=bool(enable))

    @qi.bind(qi.Bool, [])
    def getFallManagerEnabled(self):
        return self.nao.fall_manager


class ALMemory:
    def __init__(self, nao: VirtualNao):
        self.nao = nao

    @qi.bind(qi.String, [])
    def version(self):
        return self.nao.version

    def _value(self, snap, key):
        try:
            return memory_value(snap, key, self.nao.version)
        except KeyError:
            raise RuntimeError(f"ALMemory::getData: data not found: {key}") from None

    @qi.bind(qi.Dynamic, [qi.String])
    def getData(self, key):
        return self._value(self.nao.memory(), key)

    @qi.bind(qi.Dynamic, [qi.Dynamic])
    def getListData(self, keys):
        snap = self.nao.memory()
        return [self._value(snap, k) for k in keys]


class DCM:
    """NAO V5's DCM: aliases of actuator keys, timed commands merged into a schedule."""

    KINDS = {"Position/Actuator/Value": "pos", "Hardness/Actuator/Value": "hard"}

    def __init__(self, nao: VirtualNao):
        self.nao, self.aliases = nao, {}

    @qi.bind(qi.Int32, [qi.Int32])
    def getTime(self, offset):
        return self.nao.dcm_time(offset)

    @qi.bind(qi.Dynamic, [qi.Dynamic])
    def createAlias(self, params):
        name, keys = params[0], list(params[1])
        parsed = []
        for k in keys:
            dev, _, rest = k.removeprefix(DEV).partition("/")
            if not k.startswith(DEV) or dev not in robot.index or rest not in self.KINDS:
                raise RuntimeError(f"DCM createAlias: {k!r} is not a joint actuator key")
            parsed.append((self.KINDS[rest], robot.index[dev]))
        self.aliases[name] = parsed
        self.nao.rec.add("createAlias", name=name, keys=keys)
        return params

    @qi.bind(qi.Void, [qi.Dynamic])
    def setAlias(self, params):
        name, update, timing, _importance, times, values = params
        if name not in self.aliases:
            raise RuntimeError(f"DCM setAlias: unknown alias {name!r}")
        if timing != "time-separate" or update not in ("ClearAfter", "ClearAll", "Merge"):
            raise RuntimeError(f"DCM setAlias: unsupported {update!r} / {timing!r}")
        keys, times = self.aliases[name], [int(t) for t in times]
        if len(values) != len(keys) or any(len(v) != len(times) for v in values):
            raise RuntimeError("DCM setAlias: values must be one list of len(times) per key")
        body = self.nao.body
        with body.lock:
            if update != "Merge":
                first = min(times) if update == "ClearAfter" else -1
                mine = {(k, j) for k, j in keys}
                body.schedule = [e for e in body.schedule
                                 if (e[1], e[2]) not in mine or e[0] < first]
            for (kind, j), vs in zip(keys, values):
                body.schedule.extend((t, kind, j, float(v)) for t, v in zip(times, vs))
        self.nao.rec.add("setAlias", name=name, update=update, times=times,
                         values=[[float(x) for x in v] for v in values],
                         now=self.nao.dcm_time())


class ALSystem:
    def __init__(self, nao: VirtualNao):
        self.nao = nao

    @qi.bind(qi.String, [])
    def systemVersion(self):
        return self.nao.version


class ALAutonomousLife:
    def __init__(self, nao: VirtualNao):
        self.nao = nao

    @qi.bind(qi.String, [])
    def getState(self):
        return self.nao.life

    @qi.bind(qi.Void, [qi.String])
    def setState(self, state):
        if state not in ("solitary", "interactive", "disabled", "safeguard"):
            raise RuntimeError(f"ALAutonomousLife: unknown state {state!r}")
        self.nao.life = state
        self.nao.rec.add("setState", state=state)


class CrawldVirtual:
    """Test introspection (not a NAOqi service): JSON strings."""

    def __init__(self, nao: VirtualNao):
        self.nao = nao

    @qi.bind(qi.String, [qi.Int64])
    def log(self, since):
        return json.dumps(self.nao.rec.since(since))

    @qi.bind(qi.String, [])
    def state(self):
        snap = self.nao.body.snapshot()
        return json.dumps({
            **{k: snap[k].tolist() for k in ("q", "target", "stiffness")},
            "t": time.monotonic(), "steps": self.nao.body.steps,
            "fall_manager": self.nao.fall_manager, "life": self.nao.life,
            "counts": dict(self.nao.rec.counts)})


def serve(listen: str, version: str, physics: bool = False):
    """Start a virtual NAOqi; returns (session, VirtualNao). Stop with nao.stop.set()."""
    qi.logging.setLevel(qi.logging.WARNING)
    qi.logging.setFilters("-qi.path.sdklayout")
    nao = VirtualNao(version, physics)
    session = qi.Session()
    session.listenStandalone(listen)
    services = [ALMotion, ALMemory, ALSystem, ALAutonomousLife, CrawldVirtual]
    if not nao.v6:
        services.append(DCM)
    for cls in services:
        session.registerService(cls.__name__, cls(nao))
    threading.Thread(target=nao.run, name="virtual-nao-model", daemon=True).start()
    return session, nao


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bridges.virtual_naoqi", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--listen", default="tcp://127.0.0.1:9559", help="qi endpoint to serve")
    ap.add_argument("--naoqi", default="2.1.4.13", metavar="VERSION",
                    help="NAOqi version to report (< 2.8: NAO V5 with DCM; >= 2.8: NAO V6)")
    ap.add_argument("--physics", action="store_true", help="PyBullet NAO instead of kinematics")
    args = ap.parse_args(argv)
    session, nao = serve(args.listen, args.naoqi, args.physics)
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: nao.stop.set())
    print(f"virtual naoqi {args.naoqi} ready on {session.endpoints()[0]}", flush=True)
    while not nao.stop.wait(0.2):
        pass
    session.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
