"""The PyBullet NAO world: NAO H25 V5 on a plane, spawned on hands and knees and settled.

No zenoh and no clock here: the caller decides when to apply commands and step; the world
only counts physics steps, so the same seed and command sequence give bit-identical sensors.
Per control period the Python work is one setJointMotorControlArray plus a plain loop of
stepSimulation (step), and one getJointStates + getContactPoints (sensors).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pybullet as p

from crawld import kinematics as kin
from crawld import posture, robot
from crawld.config import Config
from crawld.protocol import CONTACT_BITS, Sensor

GRAVITY = 9.81

CONTACT_DISTANCE = 0.001  # m: a link this close to the ground counts as touching it

# Accelerometer position in the torso frame (V5 URDF ImuTorsoAccelerometer_frame).
IMU_OFFSET = np.array([-0.008, 0.00606, 0.027])

# URDF link → contact region (CONTACT_BITS): lower arm = hand, thigh/shin = knee, ...
_REGION = {"ForeArm": "Hand", "wrist": "Hand", "Elbow": "Hand", "Thigh": "Knee", "Tibia": "Knee",
           "ankle": "Foot", "AnklePitch": "Foot", "Neck": "Head", "Head": "Head"}

_L_HYP, _R_HYP = robot.INDEX["LHipYawPitch"], robot.INDEX["RHipYawPitch"]


def crawl_posture_vector() -> np.ndarray:
    """The crawl posture the robot is spawned and reset in: the one the CPG oscillates around."""
    return posture.crawl()


def _region(link: str, side: str) -> str:
    base = link[2:] if link[:2] in ("l_", "r_") else link[1:] if link[0] in "LR" else link
    region = _REGION.get(base, "Torso")
    return side + region if region in ("Hand", "Knee", "Foot") else region


def _check_vector(name: str, v, lo: float | None = None, hi: float | None = None) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (robot.N_JOINTS,):
        raise ValueError(f"{name}: expected {robot.N_JOINTS} values in Body order, "
                         f"got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: NaN or inf")
    if lo is not None and (np.any(a < lo) or np.any(a > hi)):
        raise ValueError(f"{name}: values must lie in {lo}..{hi}")
    return a


class SimWorld:
    """PyBullet NAO. Joint vectors are Body order (robot.NAMES), 26 values; the hands are fixed
    fists in the model (their value is accepted and echoed, never simulated)."""

    def __init__(self, cfg: Config, seed: int | None = None, gui: bool = False):
        self.cfg = cfg
        self.seed = cfg.sim.seed
        self.dt = 1.0 / cfg.sim.physics_hz
        self.control_dt = 1.0 / cfg.sim.control_hz
        use_gui = gui and bool(os.environ.get("DISPLAY"))
        self._cid = p.connect(p.GUI if use_gui else p.DIRECT)
        try:
            self.reset(seed)
        except ValueError:
            self.close()
            raise

    # -- lifecycle -------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> None:
        """Rebuild the world and settle it in the crawl posture (exact: no cached contacts)."""
        if seed is not None:
            if not isinstance(seed, int) or seed < 0:
                raise ValueError(f"seed: {seed!r} must be an integer >= 0")
            self.seed = seed
        c = self._cid
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -GRAVITY, physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0,
                                    numSolverIterations=self.cfg.sim.solver_iterations,
                                    deterministicOverlappingPairs=1,
                                    # pyramid friction: converges in fewer iterations (less
                                    # creep at rest) than the cone for the same cost
                                    enableConeFriction=0, physicsClientId=c)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        self.plane = p.createMultiBody(0, plane, physicsClientId=c)
        self.body = p.loadURDF(robot.urdf_path(),
                               flags=p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_IMPLICIT_CYLINDER,
                               physicsClientId=c)
        self._index_joints()
        sim = self.cfg.sim
        for link in [-1, *range(self._n_links)]:
            # compliant pads: a rigid 4-point stance has an arbitrary load split
            p.changeDynamics(self.body, link, lateralFriction=sim.friction,
                             contactStiffness=sim.contact_stiffness,
                             contactDamping=sim.contact_damping, physicsClientId=c)
        p.changeDynamics(self.plane, -1, lateralFriction=self.cfg.sim.friction, physicsClientId=c)
        # torso frame in the base (inertial) frame: PyBullet moves the base to the inertial frame
        info = p.getDynamicsInfo(self.body, -1, physicsClientId=c)
        self._inertial_inv = p.invertTransform(info[3], info[4])

        self.steps = 0
        self._push_force = (0.0, 0.0, 0.0)
        self._push_steps = 0
        self._acc = np.array([0.0, 0.0, GRAVITY])
        self._gyro = np.zeros(3)
        self._gyro_rng = np.random.default_rng([self.seed, 1])  # its own stream: same physics
        self._gyro_bias = np.full(3, math.radians(sim.gyro_bias_dps))
        self._stiffness = np.ones(robot.N_JOINTS)
        posture = crawl_posture_vector()
        jitter = np.random.default_rng(self.seed).uniform(-1, 1, robot.N_JOINTS)
        q0 = robot.clip_to_limits(posture + self.cfg.sim.spawn_jitter * jitter)
        q0[_R_HYP] = q0[_L_HYP]
        self._spawn(q0)
        self._state = self._base_state()
        self._ref = q0.copy()
        self.apply(posture, np.ones(robot.N_JOINTS))
        self.step(self.cfg.sim.settle_s)
        self.steps = 0

    def close(self) -> None:
        if self._cid is not None and p.isConnected(self._cid):
            p.disconnect(self._cid)
        self._cid = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _index_joints(self) -> None:
        c = self._cid
        self._n_links = p.getNumJoints(self.body, physicsClientId=c)
        by_name, self.link_names = {}, ["torso"]
        for j in range(self._n_links):
            info = p.getJointInfo(self.body, j, physicsClientId=c)
            by_name[info[1].decode()] = j
            self.link_names.append(info[12].decode())
        # Body-order positions of the simulated joints and their PyBullet indices
        self._sim = np.array([i for i, n in enumerate(robot.NAMES) if n in by_name])
        self._bidx = [by_name[robot.NAMES[i]] for i in self._sim]
        self._kp = [self.cfg.sim.kp] * len(self._bidx)
        self._kd = [self.cfg.sim.kd] * len(self._bidx)
        self._zero = [0.0] * len(self._bidx)
        # contact bit of every link (index + 1, the base is −1)
        self._bits = []
        for name in self.link_names:
            side = name[0].upper() if name[0] in "LRlr" and name != "torso" else ""
            self._bits.append(1 << CONTACT_BITS.index(_region(name, side)))

    def _spawn(self, q0: np.ndarray) -> None:
        """Place the robot with fists and knee pads just touching the plane, torso pitched so
        that both pairs touch together."""
        f = kin.joint_frames(q0)
        knee = [f[s + "KneePitch"][:3, 3] for s in "LR"]  # knee-pad sphere centres, r 0.03
        fist = [(f[s + "WristYaw"] @ np.array([kin.HandOffsetX, 0, -kin.HandOffsetZ, 1]))[:3]
                for s in "LR"]

        def heights(pitch: float) -> tuple[float, float]:
            r = kin.rot_y(pitch)
            return (min((r @ x)[2] for x in fist) - 0.022, min((r @ x)[2] for x in knee) - 0.03)

        lo, hi = 0.0, math.pi / 2  # fists above the knees when upright, below when prone
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            fz, kz = heights(mid)
            lo, hi = (mid, hi) if fz > kz else (lo, mid)
        pitch = 0.5 * (lo + hi)
        z = -min(heights(pitch)) + 0.002
        orn = p.getQuaternionFromEuler((0, pitch, 0))
        pos, orn = p.multiplyTransforms((0, 0, z), orn, *p.invertTransform(*self._inertial_inv))
        c = self._cid
        p.resetBasePositionAndOrientation(self.body, pos, orn, physicsClientId=c)
        for i, j in zip(self._sim, self._bidx):
            p.resetJointState(self.body, j, float(q0[i]), 0.0, physicsClientId=c)

    # -- commands --------------------------------------------------------------------------

    def apply(self, q_target, stiffness, speed_limit: float | None = None) -> None:
        """Position targets (clipped to NAO's limits) with motor force = effort × stiffness;
        stiffness 0 leaves the joint limp. The motors are driven from the next step() on."""
        q = robot.clip_to_limits(_check_vector("q_target", q_target))
        s = _check_vector("stiffness", stiffness, 0.0, 1.0).copy()
        if speed_limit is not None and not (0 < speed_limit <= 1 and math.isfinite(speed_limit)):
            raise ValueError(f"speed_limit: {speed_limit} outside (0, 1]")
        q[_R_HYP], s[_R_HYP] = q[_L_HYP], s[_L_HYP]  # one motor drives both HipYawPitch joints
        self._goal, self._stiffness = q, s
        self._speed = 1.0 if speed_limit is None else speed_limit
        self._dirty = True

    def drive(self, seconds: float) -> None:
        """Send the motor commands for the next `seconds` of physics (step() calls this once
        per control period): the reference moves toward the target by at most speed_limit ×
        the joint's max velocity × seconds, as NAO's servos cannot go faster."""
        if not self._dirty and np.array_equal(self._ref, self._goal):
            return
        limit = self._speed * robot.VELOCITY * seconds
        self._ref = self._ref + np.clip(self._goal - self._ref, -limit, limit)
        self._dirty = False
        sim = self._sim
        # force 0 under POSITION_CONTROL caps the motor impulse at 0: the joint is limp
        p.setJointMotorControlArray(
            self.body, self._bidx, p.POSITION_CONTROL,
            targetPositions=self._ref[sim].tolist(), targetVelocities=self._zero,
            forces=(robot.EFFORT[sim] * self._stiffness[sim]).tolist(),
            positionGains=self._kp, velocityGains=self._kd, physicsClientId=self._cid)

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
        c, body = self._cid, self.body
        chunk = max(1, round(self.control_dt / self.dt))  # physics steps per control period
        for first in range(0, n, chunk):
            k = min(chunk, n - first)
            self.drive(k * self.dt)
            for _ in range(k):
                if self._push_steps > 0:
                    com = p.getBasePositionAndOrientation(body, physicsClientId=c)[0]
                    p.applyExternalForce(body, -1, self._push_force, com, p.WORLD_FRAME,
                                         physicsClientId=c)
                    self._push_steps -= 1
                p.stepSimulation(physicsClientId=c)
        self.steps += n
        v0, r0 = self._state[3], self._state[2]
        self._state = self._base_state()
        # accelerometer: mean acceleration over the steps, as specific force in the torso frame
        a = (self._state[3] - v0) / (n * self.dt)
        a[2] += GRAVITY
        self._acc = self._state[2].T @ a
        # gyroscope: the mean body rate over the steps (a real gyro is band-limited: sampling
        # the instantaneous rate would alias the impacts), plus bias and white noise
        noise = math.radians(self.cfg.sim.gyro_noise_dps)
        self._gyro = (kin.rotation_vector(r0.T @ self._state[2]) / (n * self.dt)
                      + self._gyro_bias + noise * self._gyro_rng.standard_normal(3))

    # -- state -----------------------------------------------------------------------------

    @property
    def sim_time(self) -> float:
        return self.steps * self.dt

    @property
    def client(self) -> int:
        """PyBullet physics client id (for inspection in tests and benchmarks)."""
        return self._cid

    def _base_state(self):
        """Torso frame (position, quaternion, rotation matrix), accelerometer velocity and
        angular velocity, all in the world frame; PyBullet reports the inertial frame."""
        c, body = self._cid, self.body
        com, orn = p.getBasePositionAndOrientation(body, physicsClientId=c)
        v, w = p.getBaseVelocity(body, physicsClientId=c)
        pos, orn = p.multiplyTransforms(com, orn, *self._inertial_inv)
        r = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        lever = np.array(pos) + r @ IMU_OFFSET - com  # from the centre of mass to the IMU
        w = np.array(w)
        v_imu = np.array(v) + (w[1] * lever[2] - w[2] * lever[1],
                               w[2] * lever[0] - w[0] * lever[2],
                               w[0] * lever[1] - w[1] * lever[0])
        return np.array(pos), np.array(orn), r, v_imu, w

    def torso_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Torso frame in the world: position xyz, quaternion xyzw (not the inertial frame)."""
        return self._state[0].copy(), self._state[1].copy()

    def _contacts(self):
        pts = p.getContactPoints(self.body, self.plane, physicsClientId=self._cid)
        return [pt[3] + 1 for pt in pts if pt[8] <= CONTACT_DISTANCE]

    def contact_links(self) -> set[str]:
        """Names of the robot links touching the ground."""
        return {self.link_names[i] for i in self._contacts()}

    def sensors(self) -> Sensor:
        """One sample. seq, stamp_ns and ack are left 0 for the caller."""
        states = p.getJointStates(self.body, self._bidx, physicsClientId=self._cid)
        q = self._goal.copy()  # the fixed hands echo their target
        dq = np.zeros(robot.N_JOINTS)
        q[self._sim] = [s[0] for s in states]
        dq[self._sim] = [s[1] for s in states]
        pos, orn = self._state[0], self._state[1]
        contacts = 0
        for i in self._contacts():
            contacts |= self._bits[i]
        return Sensor(
            seq=0, stamp_ns=0, sim_time=self.sim_time, ack=0, q=q, dq=dq,
            stiffness=self._stiffness.copy(),
            imu_angle=np.array(p.getEulerFromQuaternion(orn)),  # AngleX, AngleY, AngleZ
            gyro=self._gyro.copy(), acc=self._acc.copy(), contacts=contacts,
            pose=np.concatenate([pos, orn]), pose_valid=True)
