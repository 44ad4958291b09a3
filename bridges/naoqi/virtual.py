"""A virtual NAOqi for tests and demos, served by a real libqi session (standalone service
directory, the way a robot's naoqi serves its modules).

    python -m bridges.naoqi.virtual --listen tcp://127.0.0.1:PORT [--naoqi 2.1.4.13] [--physics]
        [--set sim.joint_temp_c=63 ...]

Services with NAOqi's documented method names and argument shapes: ALMotion, ALMemory,
ALSystem, ALAutonomousLife and, for NAOqi < 2.8 (NAO V5), DCM. Joints are a kinematic model
(each stiff joint moves toward its target at a capped speed; the IMU stays level) or, with
--physics, the PyBullet NAO of bridges.sim.pybullet_world (the model: bridges/naoqi/virtual_model.py).
Health (joint temperature, status, current; battery charge, current) comes from the sim's heat
and battery models: the world's with physics, a model of its own when kinematic, where a joint
heats only by the load --load gives it. NAOqi ≥ 2.8 refreshes ALMemory Device keys at only
2 Hz, as NAO V6 does. The extra service CrawldVirtual lets tests see what was received:
a call log with CLOCK_MONOTONIC timestamps, counters and the model state, and `override`, which
makes ALMemory serve a given value for a key (a NaN temperature, a status of 7) until cleared.
--set applies crawld config (sim.*: the heat and battery models).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time

import numpy as np
import qi

from bridges.naoqi.backends import version_tuple
from bridges.naoqi.virtual_model import (CYCLE_S, DEV, MIN_PAUSE_S, V6_MEMORY_PERIOD_S,  # noqa: F401
                                         Body, Recorder,
                                         memory_value, resolve, spread)
from crawld.robots import NAO as robot


class VirtualNao:
    """The model, the recorder and the clock shared by all services."""

    def __init__(self, version: str, physics: bool, cfg=None):
        self.version = version
        self.v6 = version_tuple(version) >= (2, 8)
        self.body = Body(physics, cfg)
        self.overrides: dict = {}  # ALMemory key → value served instead of the model's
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
            deadline = max(deadline + CYCLE_S, time.monotonic())  # behind: slower, not bunched
            # always a pause: the physics holds the GIL while it steps, and a loaded box must
            # still leave the qi threads time to answer (the model then runs behind the clock)
            self.stop.wait(max(MIN_PAUSE_S, deadline - time.monotonic()))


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
        if key in self.nao.overrides:
            return self.nao.overrides[key]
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

    @qi.bind(qi.Void, [qi.String])
    def override(self, values):
        """JSON {key: value}: ALMemory serves value for key ("nan" is a float NaN); a null
        value clears that key's override."""
        for k, v in json.loads(values).items():
            if v is None:
                self.nao.overrides.pop(k, None)
            else:
                self.nao.overrides[k] = float("nan") if v == "nan" else v

    @qi.bind(qi.Void, [qi.String])
    def set_temperature(self, values):
        """JSON {joint: °C}: the kinematic heat model's joint is at that temperature now (a test
        starts a joint hot at the moment it needs, not seconds before the crawl)."""
        body = self.nao.body
        if body.thermal is None:
            raise RuntimeError("set_temperature: only the kinematic model (no --physics)")
        with body.lock:
            for name, c in json.loads(values).items():
                body.thermal.temperature[robot.index[name]] = float(c)
            body._heat(0.0)

    @qi.bind(qi.String, [])
    def state(self):
        snap = self.nao.body.snapshot()
        return json.dumps({
            **{k: snap[k].tolist() for k in ("q", "target", "stiffness")},
            "t": time.monotonic(), "steps": self.nao.body.steps,
            "fall_manager": self.nao.fall_manager, "life": self.nao.life,
            "counts": dict(self.nao.rec.counts)})


def serve(listen: str, version: str, physics: bool = False, cfg=None):
    """Start a virtual NAOqi; returns (session, VirtualNao). Stop with nao.stop.set()."""
    qi.logging.setLevel(qi.logging.WARNING)
    qi.logging.setFilters("-qi.path.sdklayout")
    nao = VirtualNao(version, physics, cfg)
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
    ap = argparse.ArgumentParser(prog="python -m bridges.naoqi.virtual", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--listen", default="tcp://127.0.0.1:9559", help="qi endpoint to serve")
    ap.add_argument("--naoqi", default="2.1.4.13", metavar="VERSION",
                    help="NAOqi version to report (< 2.8: NAO V5 with DCM; >= 2.8: NAO V6)")
    ap.add_argument("--physics", action="store_true", help="PyBullet NAO instead of kinematics")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="crawld config (e.g. sim.joint_temp_c=63), as crawld's --set")
    ap.add_argument("--load", action="append", default=[], metavar="JOINT=FRACTION",
                    help="kinematic model: the joint holds FRACTION of its rated torque while "
                         "stiff, and heats by it (e.g. LShoulderPitch=1.1)")
    args = ap.parse_args(argv)
    loads = {}
    for item in args.load:
        name, _, value = item.partition("=")
        try:
            loads[robot.index[name]] = float(value)
        except (KeyError, ValueError):
            print(f"--load {item!r}: expected JOINT=FRACTION with a joint of "
                  f"{', '.join(robot.names)}", file=sys.stderr)
            return 2
    from crawld.config import ConfigError, load

    try:
        cfg = load(None, args.set)
    except ConfigError as e:
        print(f"config error: {e}", file=sys.stderr)
        return 2
    session, nao = serve(args.listen, args.naoqi, args.physics, cfg)
    for j, v in loads.items():
        nao.body.load[j] = v
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: nao.stop.set())
    print(f"virtual naoqi {args.naoqi} ready on {session.endpoints()[0]}", flush=True)
    while not nao.stop.wait(0.2):
        pass
    session.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
