"""The PyBullet world (bridges.sim.world.World on PyBullet), the robot of config robot.model.

Per control period the Python work is one setJointMotorControlArray plus a plain loop of
stepSimulation (step), and one getJointStates + getContactPoints (sensors).
"""

from __future__ import annotations

import os

import numpy as np
import pybullet as p

from bridges.sim.world import (CONTACT_DISTANCE, GRAVITY, World, contact_bit,
                               crawl_posture_vector, imu_velocity)
from crawld.link.protocol import CONTACT_BITS
from crawld.config import Config

__all__ = ["SimWorld", "crawl_posture_vector"]


class SimWorld(World):
    """PyBullet NAO: position motors (sim.kp, sim.kd) capped at effort × stiffness, compliant
    contact pads (sim.contact_stiffness N/m, sim.contact_damping N·s/m), pyramid friction."""

    engine = "pybullet"

    def __init__(self, cfg: Config, seed: int | None = None, gui: bool = False):
        super().__init__(cfg, seed)
        use_gui = gui and bool(os.environ.get("DISPLAY"))
        self._cid = p.connect(p.GUI if use_gui else p.DIRECT)
        try:
            self.reset(seed)
        except ValueError:
            self.close()
            raise

    def close(self) -> None:
        if self._cid is not None and p.isConnected(self._cid):
            p.disconnect(self._cid)
        self._cid = None

    def _build(self) -> None:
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
        self.body = p.loadURDF(self.robot.urdf,
                               flags=p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_IMPLICIT_CYLINDER,
                               physicsClientId=c)
        self._index_joints()
        sim = self.cfg.sim
        # Bullet's own coefficient when set (its hard Coulomb friction stick-slips where MuJoCo's
        # regularised one creeps); Bullet multiplies the two bodies' coefficients at a contact
        mu = sim.friction if sim.bullet_friction is None else sim.bullet_friction
        hand = mu if sim.bullet_hand_friction is None else sim.bullet_hand_friction
        for link in [-1, *range(self._n_links)]:
            # compliant pads: a rigid 4-point stance has an arbitrary load split
            p.changeDynamics(self.body, link,
                             lateralFriction=hand if _is_hand(self.link_names[link + 1]) else mu,
                             contactStiffness=sim.contact_stiffness,
                             contactDamping=sim.contact_damping, physicsClientId=c)
        p.changeDynamics(self.plane, -1, lateralFriction=mu, physicsClientId=c)
        # torso frame in the base (inertial) frame: PyBullet moves the base to the inertial frame
        info = p.getDynamicsInfo(self.body, -1, physicsClientId=c)
        self._inertial_inv = p.invertTransform(info[3], info[4])

    def _index_joints(self) -> None:
        c = self._cid
        self._n_links = p.getNumJoints(self.body, physicsClientId=c)
        robot = self.robot
        by_name, self.link_names = {}, [robot.base_link]
        for j in range(self._n_links):
            info = p.getJointInfo(self.body, j, physicsClientId=c)
            by_name[info[1].decode()] = j
            self.link_names.append(info[12].decode())
        # Body-order positions of the simulated joints and their PyBullet indices
        self._sim = np.array([i for i, n in enumerate(robot.names) if n in by_name])
        self._bidx = [by_name[robot.names[i]] for i in self._sim]
        self._sim_list = self._sim.tolist()
        self._kp = [self.cfg.sim.kp] * len(self._bidx)
        self._kd = [self.cfg.sim.kd] * len(self._bidx)
        self._zero = [0.0] * len(self._bidx)

    def _place(self, z: float, pitch: float, q0: np.ndarray) -> None:
        orn = p.getQuaternionFromEuler((0, pitch, 0))
        pos, orn = p.multiplyTransforms((0, 0, z), orn, *p.invertTransform(*self._inertial_inv))
        c = self._cid
        p.resetBasePositionAndOrientation(self.body, pos, orn, physicsClientId=c)
        for i, j in zip(self._sim, self._bidx):
            p.resetJointState(self.body, j, float(q0[i]), 0.0, physicsClientId=c)

    def _motors(self, ref: np.ndarray, force: np.ndarray | None) -> None:
        if force is not None:
            self._forces = force.tolist()
        # force 0 under POSITION_CONTROL caps the motor impulse at 0: the joint is limp
        p.setJointMotorControlArray(
            self.body, self._bidx, p.POSITION_CONTROL,
            targetPositions=ref.tolist(), targetVelocities=self._zero,
            forces=self._forces, positionGains=self._kp, velocityGains=self._kd,
            physicsClientId=self._cid)

    def _advance(self, k: int) -> None:
        c, body = self._cid, self.body
        for _ in range(k):
            if self._push_steps > 0:
                com = p.getBasePositionAndOrientation(body, physicsClientId=c)[0]
                p.applyExternalForce(body, -1, self._push_force, com, p.WORLD_FRAME,
                                     physicsClientId=c)
                self._push_steps -= 1
            p.stepSimulation(physicsClientId=c)

    def physics(self, n: int) -> None:
        for _ in range(n):
            p.stepSimulation(physicsClientId=self._cid)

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
        return pos, orn, r, imu_velocity(pos, r, com, v, w, self.imu_offset)

    def _joints(self):
        states = self._states = p.getJointStates(self.body, self._bidx, physicsClientId=self._cid)
        q, dq = self._goal.tolist(), [0.0] * self.robot.n_joints  # the hands echo their target
        for i, s in zip(self._sim_list, states):
            q[i], dq[i] = s[0], s[1]
        return np.array(q), np.array(dq)

    def _torques(self) -> np.ndarray:
        tau = np.zeros(self.robot.n_joints)  # the applied motor torque of _joints' read
        tau[self._sim] = [s[3] for s in self._states]
        return tau

    def _imu_angle(self) -> np.ndarray:
        return np.array(p.getEulerFromQuaternion(self._state[1]))  # AngleX, AngleY, AngleZ

    def _contacts(self):
        pts = p.getContactPoints(self.body, self.plane, physicsClientId=self._cid)
        return [pt[3] + 1 for pt in pts if pt[8] <= CONTACT_DISTANCE]


_HANDS = (1 << CONTACT_BITS.index("LHand")) | (1 << CONTACT_BITS.index("RHand"))


def _is_hand(link: str) -> bool:
    """A link of the hand contact region (forearm to hand: bridges.sim.world's region map)."""
    return bool(contact_bit(link) & _HANDS)
