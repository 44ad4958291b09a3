"""The simulated world, engine-independent: the robot of config robot.model (the NAO H25 V5 by
default, crawld.robots) on a plane, spawned on hands and knees and settled; what the bridge (bridges/sim/bridge.py) drives, with one engine underneath (PyBullet in
bridges/sim/pybullet_world.py, MuJoCo in bridges/sim/mujoco_world.py).

No zenoh and no clock here: the caller decides when to apply commands and step; the world only
counts physics steps, so the same seed and command sequence give bit-identical sensors. What is
the same in both engines lives here, once: validation, the servo reference (NAO's joint speed
limit), stiffness as motor effort, the spawn pose, the IMU model (accelerometer, gyro bias and
noise), contact regions and the sensor sample. An engine supplies the physics.
"""

from __future__ import annotations

import math

import numpy as np

from crawld.core.rotations import rotation_vector3
from crawld.core.thermal import ThermalModel
from crawld import robots
from crawld.config import Config
from crawld.link import protocol
from crawld.link.protocol import CONTACT_BITS, Sensor

# what the sim's health models give (no battery temperature: not modelled, so not sent)
SIM_HAS = (protocol.HAS_TEMPERATURE | protocol.HAS_CURRENT | protocol.HAS_TEMP_STATUS
           | protocol.HAS_BATTERY | protocol.HAS_BATTERY_CURRENT | protocol.HAS_CHARGING)

GRAVITY = 9.81
CONTACT_DISTANCE = 0.001  # m: a link this close to the ground counts as touching it
# URDF link → contact region (CONTACT_BITS): lower arm = hand, thigh/shin = knee, ... (NAO's
# links, then the iCub's, side prefix dropped)
_REGION = {"ForeArm": "Hand", "wrist": "Hand", "Elbow": "Hand", "Thigh": "Knee", "Tibia": "Knee",
           "ankle": "Foot", "AnklePitch": "Foot", "Neck": "Head", "Head": "Head",
           "forearm": "Hand", "hand": "Hand", "wrist_1": "Hand", "elbow_1": "Hand",
           "upper_leg": "Knee", "lower_leg": "Knee", "ankle_1": "Foot", "ankle_2": "Foot",
           "neck_1": "Head", "neck_2": "Head", "head": "Head"}


def crawl_posture_vector(robot: robots.Robot | None = None) -> np.ndarray:
    """The crawl posture the robot is spawned and reset in: the one the CPG oscillates around."""
    return (robot or robots.NAO).crawl()


def contact_bit(link: str) -> int:
    """The CONTACT_BITS bit of a URDF link."""
    side = link[0].upper() if link[0] in "LRlr" and link != "torso" else ""
    base = link[2:] if link[:2] in ("l_", "r_") else link[1:] if link[0] in "LR" else link
    region = _REGION.get(base, "Torso")
    return 1 << CONTACT_BITS.index(side + region if region in ("Hand", "Knee", "Foot") else region)


def check_vector(name: str, v, lo: float | None = None, hi: float | None = None,
                 n: int = 26) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected {n} values in Body order, "
                         f"got shape {a.shape}")
    values = a.tolist()  # 26 floats: plain Python is cheaper than numpy reductions
    if not all(map(math.isfinite, values)):
        raise ValueError(f"{name}: NaN or inf")
    if lo is not None and (min(values) < lo or max(values) > hi):
        raise ValueError(f"{name}: values must lie in {lo}..{hi}")
    return a


def _normals(rng: np.random.Generator):
    """The generator's standard normals one by one, drawn 768 at a time: the same sequence as
    three per control period, without paying a draw every period."""
    while True:
        yield from rng.standard_normal(768).tolist()


def imu_velocity(pos, r, com, v, w, offset: np.ndarray) -> tuple[float, float, float]:
    """World velocity of the accelerometer (at offset in the torso frame) from the velocity v
    of point com and the rate w (three floats each; r the torso rotation matrix). Plain floats,
    as this runs every control period; numpy's matmul kept (it fuses multiply-adds: plain
    floats would round differently)."""
    ox, oy, oz = (r @ offset).tolist()
    lx, ly, lz = pos[0] + ox - com[0], pos[1] + oy - com[1], pos[2] + oz - com[2]
    wx, wy, wz = w
    return v[0] + (wy * lz - wz * ly), v[1] + (wz * lx - wx * lz), v[2] + (wx * ly - wy * lx)


class World:
    """A simulated robot (self.robot, config robot.model). Joint vectors are its body order
    (robot.names); joints the model lacks (the NAO's hands: fixed fists) are accepted and
    echoed, never simulated.

    An engine implements: _build() (a fresh world with the robot loaded; sets self._sim, the
    Body-order indices it simulates, and self.link_names, torso first), _place(z, pitch, q0),
    _motors(ref, force) for the simulated joints (force None: unchanged since the last call),
    _advance(k) physics steps (applying self._push_force to the torso while
    self._push_steps > 0, counting it down), _base_state() → (position, quaternion xyzw,
    rotation matrix, accelerometer velocity; the vectors as three or four floats), _joints() →
    (q, dq) in Body order (the hands echo self._goal, at speed 0), _torques() → the joint
    torques of the last step in Body order (0 where not simulated), _imu_angle(), _contacts() →
    link indices;
    physics(n): n bare engine steps, nothing else (the baseline of `crawld bench sim`)."""

    engine = ""

    def __init__(self, cfg: Config, seed: int | None = None):
        self.cfg = cfg
        self.robot = robot = robots.get(cfg.robot.model)
        if robot.spawn_pose is None:
            raise ValueError(f"robot.model = {robot.name!r}: the robot has no simulation model")
        self.imu_offset = np.array(robot.imu_offset, dtype=float)
        # NAO: one motor drives both HipYawPitch joints (None: no coupled joints)
        self._coupled = ((robot.index["LHipYawPitch"], robot.index["RHipYawPitch"])
                         if "LHipYawPitch" in robot.index else None)
        self.seed = cfg.sim.seed
        self.dt = 1.0 / cfg.sim.physics_hz
        self.control_dt = 1.0 / cfg.sim.control_hz
        self._chunk = max(1, round(self.control_dt / self.dt))  # physics steps per period

    # -- lifecycle -------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> None:
        """Rebuild the world and settle it in the crawl posture (exact: no cached contacts)."""
        if seed is not None:
            if not isinstance(seed, int) or seed < 0:
                raise ValueError(f"seed: {seed!r} must be an integer >= 0")
            self.seed = seed
        self._build()
        self._bits = [contact_bit(name) for name in self.link_names]
        sim = self.cfg.sim
        self.steps = 0
        self._push_force = (0.0, 0.0, 0.0)
        self._push_steps = 0
        self._acc = np.array([0.0, 0.0, GRAVITY])
        self._gyro = (0.0, 0.0, 0.0)
        self._gyro_noise = _normals(np.random.default_rng([self.seed, 1]))  # its own stream
        self._gyro_bias = math.radians(sim.gyro_bias_dps)  # the same on each axis
        robot = self.robot
        self._stiffness = np.ones(robot.n_joints)
        self._stiffness_in = b""  # none accepted yet: the new world gets its motor force
        self._limit_key = None
        crawl = crawl_posture_vector(robot)
        jitter = np.random.default_rng(self.seed).uniform(-1, 1, robot.n_joints)
        q0 = robot.clip(crawl + sim.spawn_jitter * jitter)
        if self._coupled:
            q0[self._coupled[1]] = q0[self._coupled[0]]
        self._place(*robot.spawn_pose(q0), q0)
        self._state = self._base_state()
        self._ref = q0.copy()
        self.apply(crawl, np.ones(robot.n_joints))
        self.step(sim.settle_s)
        self.steps = 0
        self.thermal = ThermalModel(
            robot.names, robot.effort, ambient_c=sim.ambient_c,
            t0_c=sim.ambient_c if sim.joint_temp_c is None else sim.joint_temp_c,
            r_th=sim.thermal_r_kw, tau_s=sim.thermal_tau_s, capacity_wh=sim.battery_wh,
            base_w=sim.base_load_w, charge0=sim.battery_charge, status_c=tuple(sim.status_c))
        self._thermal_t = 0.0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- commands --------------------------------------------------------------------------

    def apply(self, q_target, stiffness, speed_limit: float | None = None) -> None:
        """Position targets (clipped to NAO's limits) with motor force = effort × stiffness;
        stiffness 0 leaves the joint limp. The motors are driven from the next step() on."""
        robot, n = self.robot, self.robot.n_joints
        q = robot.clip(check_vector("q_target", q_target, n=n))
        s = np.asarray(stiffness, dtype=float)
        # the stiffness seldom changes: bit for bit the last one accepted, it is valid and sent
        changed = s.shape != (n,) or s.tobytes() != self._stiffness_in
        if changed:
            s = check_vector("stiffness", s, 0.0, 1.0, n=n)
        if speed_limit is not None and not (0 < speed_limit <= 1 and math.isfinite(speed_limit)):
            raise ValueError(f"speed_limit: {speed_limit} outside (0, 1]")
        c = self._coupled
        if c:
            q[c[1]] = q[c[0]]  # one motor drives both HipYawPitch joints
        self._goal = q
        if changed:
            self._stiffness_in = s.tobytes()
            s = s.copy()
            if c:
                s[c[1]] = s[c[0]]
            self._stiffness, self._force = s, None  # drive() sends the new force
        self._speed = 1.0 if speed_limit is None else speed_limit
        self._dirty = True

    def drive(self, seconds: float) -> None:
        """Send the motor commands for the next `seconds` of physics (step() calls this once
        per control period): the reference moves toward the target by at most speed_limit ×
        the joint's max velocity × seconds, as NAO's servos cannot go faster."""
        if not self._dirty and np.array_equal(self._ref, self._goal):
            return
        if self._limit_key != (self._speed, seconds):  # the same every period: computed once
            limit = self._speed * self.robot.velocity * seconds
            self._limit, self._limit_key = (-limit, limit), (self._speed, seconds)
        lo, hi = self._limit
        self._ref = self._ref + np.minimum(np.maximum(self._goal - self._ref, lo), hi)  # clip
        self._dirty = False
        sim, force = self._sim, None
        if self._force is None:
            force = self._force = self.robot.effort[sim] * self._stiffness[sim]
        self._motors(self._ref[sim], force)

    def push(self, force_xyz, duration: float) -> None:
        """World-frame force (N) on the torso centre of mass for the next `duration` seconds."""
        f = np.asarray(force_xyz, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise ValueError("force: expected three finite numbers [fx, fy, fz] in newtons")
        if not (math.isfinite(duration) and 0 <= duration <= 60):
            raise ValueError(f"duration: {duration} outside 0..60 s")
        self._push_force = tuple(f.tolist())
        self._push_steps = round(duration / self.dt)

    def step(self, seconds: float) -> None:
        """Advance physics by round(seconds · physics_hz) steps."""
        n = round(seconds / self.dt)
        if n < 0:
            raise ValueError(f"seconds: {seconds} must be >= 0")
        if n == 0:
            return
        chunk = self._chunk
        for first in range(0, n, chunk):
            k = min(chunk, n - first)
            self.drive(k * self.dt)
            self._advance(k)
        self.steps += n
        r0, v0 = self._state[2:]
        self._state = self._base_state()
        r, v = self._state[2:]
        t = n * self.dt
        # accelerometer: mean acceleration over the steps, as specific force in the torso frame
        # (plain floats for the 3-vectors: small numpy operations cost more than the maths)
        self._acc = r.T @ np.array(((v[0] - v0[0]) / t, (v[1] - v0[1]) / t,
                                    (v[2] - v0[2]) / t + GRAVITY))
        # gyroscope: the mean body rate over the steps (a real gyro is band-limited: sampling
        # the instantaneous rate would alias the impacts), plus bias and white noise
        noise, bias = math.radians(self.cfg.sim.gyro_noise_dps), self._gyro_bias
        rx, ry, rz = rotation_vector3(r0.T @ r)
        e = self._gyro_noise
        self._gyro = (rx / t + bias + noise * next(e), ry / t + bias + noise * next(e),
                      rz / t + bias + noise * next(e))

    # -- state -----------------------------------------------------------------------------

    @property
    def sim_time(self) -> float:
        return self.steps * self.dt

    def torso_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Torso frame in the world: position xyz, quaternion xyzw (not the inertial frame)."""
        return np.array(self._state[0]), np.array(self._state[1])

    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The torso pose read from the engine now (torso_pose is the one of the last step)."""
        pos, orn = self._base_state()[:2]
        return np.asarray(pos), np.asarray(orn)

    def contact_links(self) -> set[str]:
        """Names of the robot links touching the ground."""
        return {self.link_names[i] for i in self._contacts()}

    def sensors(self) -> Sensor:
        """One sample. seq, stamp_ns and ack are left 0 for the caller."""
        q, dq = self._joints()
        pos, orn = self._state[0], self._state[1]
        contacts = 0
        for i in self._contacts():
            contacts |= self._bits[i]
        th, t = self.thermal, self.sim_time
        th.step(t - self._thermal_t, self._torques(), dq)  # the torques held since the last one
        self._thermal_t = t
        return Sensor(
            seq=0, stamp_ns=0, sim_time=t, ack=0, q=q, dq=dq,
            stiffness=self._stiffness.copy(), imu_angle=self._imu_angle(),
            gyro=np.array(self._gyro), acc=self._acc.copy(), contacts=contacts,
            battery=th.charge, pose=np.array((*pos, *orn)), pose_valid=True,
            temperature=th.temperature.copy(), current=th.current.copy(),
            temp_status=th.status(), battery_current=th.battery_current(), has=SIM_HAS)
