"""The MuJoCo world (bridges.sim.world.World on MuJoCo), compiled from the same URDF as PyBullet's
(the robot's: crawld/robots/nao/description/nao.urdf, the iCub's prepared model; masses,
inertias, limits, the primitive collision shapes and knee pads) with a free base added, a
plane, and one position servo per simulated joint.

What the settings mean here (docs/gait.md, "Two engines"):
- stiffness: the servo's force range, ± effort × stiffness (0 limp), as PyBullet's motor cap;
  the servo itself is stiff (full effort at SERVO_ERROR_RAD) and damped, with the motor's
  reflected inertia as armature, so it tracks like PyBullet's constraint motor.
- sim.friction: the sliding friction of every robot geom and of the plane (pyramidal cone,
  condim 3, as PyBullet's pyramid friction).
- sim.contact_stiffness / contact_damping (N/m, N·s/m): a spring-damper contact carrying a
  quarter of the robot (one pad of four), in MuJoCo's direct form solref = (−k/m, −c/m).
- contacts: every geom reports the floor within CONTACT_DISTANCE (margin = gap: reported, no
  force before touching), as PyBullet's contact points within that distance.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from bridges.sim.world import CONTACT_DISTANCE, GRAVITY, World, imu_velocity
from crawld.config import Config

SERVO_ERROR_RAD = 0.02  # full effort at this position error
ARMATURE = 0.005  # kg·m², reflected motor inertia per joint
SERVO_DAMPING_RATIO = 3.0  # of the servo on the armature alone (docs/gait.md: 1 wobbles)
_ZERO = np.zeros(1)  # the hands' speed, gathered by _joints
# the free base, as URDF: MuJoCo's URDF import makes a floating joint a free joint
_FREE_BASE = ('<link name="world"/><joint name="base" type="floating"><parent link="world"/>'
              '<child link="{base}"/></joint>\n')


def _solref(cfg_sim, pad_mass: float) -> list[float]:
    """The configured contact spring and damper on a pad of pad_mass, in MuJoCo's direct form
    (negative solref: stiffness and damping per unit mass)."""
    return [-cfg_sim.contact_stiffness / pad_mass, -cfg_sim.contact_damping / pad_mass]


class MjWorld(World):
    engine = "mujoco"

    def __init__(self, cfg: Config, seed: int | None = None):
        super().__init__(cfg, seed)
        self.model = self.data = None
        self.reset(seed)

    def close(self) -> None:
        self.model = self.data = None

    def _spec(self) -> mujoco.MjSpec:
        robot = self.robot
        urdf = Path(robot.urdf).read_text()
        i = urdf.index(f'<link name="{robot.base_link}"')
        spec = mujoco.MjSpec.from_string(urdf[:i] + _FREE_BASE.format(base=robot.base_link)
                                         + urdf[i:])
        spec.compiler.discardvisual = True  # the visual meshes are the 3D view's, not physics
        sim, opt = self.cfg.sim, spec.option
        opt.timestep = self.dt
        opt.gravity = [0.0, 0.0, -GRAVITY]
        opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # the servo damping, implicit
        opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
        opt.iterations = max(sim.solver_iterations, 20)
        mass = sum(b.mass for b in spec.bodies)
        solref = _solref(sim, mass / 4)
        for g in spec.geoms:
            g.friction = [sim.friction, 0.005, 0.0001]
            g.solref = solref
            g.condim = 3
            g.contype, g.conaffinity = 1, 0  # the robot touches the floor, not itself (as PyBullet)
            g.margin = g.gap = CONTACT_DISTANCE
        floor = spec.worldbody.add_geom()
        floor.name, floor.type = "floor", mujoco.mjtGeom.mjGEOM_PLANE
        floor.size = [0.0, 0.0, 1.0]  # infinite
        floor.friction = [sim.friction, 0.005, 0.0001]
        floor.solref = solref
        floor.contype, floor.conaffinity = 0, 1
        names = {j.name for j in spec.joints}
        self._sim = np.array([i for i, n in enumerate(robot.names) if n in names])
        for i in self._sim:
            e = float(robot.effort[i])
            kp = e / SERVO_ERROR_RAD
            a = spec.add_actuator()
            a.name, a.target = robot.names[i], robot.names[i]
            a.trntype = mujoco.mjtTrn.mjTRN_JOINT
            a.set_to_position(kp=kp, kv=2 * SERVO_DAMPING_RATIO * math.sqrt(kp * ARMATURE))
            a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            a.forcerange = [-e, e]
        for j in spec.joints:
            if j.name in names:
                j.armature = ARMATURE
        return spec

    def _build(self) -> None:
        robot = self.robot
        m = self.model = self._spec().compile()
        self.data = mujoco.MjData(m)
        self.link_names = [m.body(b).name for b in range(1, m.nbody)]  # torso first
        self._torso = b = 1
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor") == 0  # see _contacts
        self._qadr = np.array([m.jnt_qposadr[m.joint(robot.names[i]).id] for i in self._sim])
        self._vadr = np.array([m.jnt_dofadr[m.joint(robot.names[i]).id] for i in self._sim])
        # views into MjData (its arrays stay put): attribute lookups cost per period
        d = self.data
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._xpos, self._xquat, self._xmat = d.xpos[b], d.xquat[b], d.xmat[b].reshape(3, 3)
        self._cvel, self._com = d.cvel[b], d.subtree_com[m.body_rootid[b]]
        self._geom_link = (m.geom_bodyid - 1).tolist()  # link index (link_names) of each geom
        # _joints gathers from [qpos, qvel, Body-order targets, 0]: the hands echo their target
        hands = np.setdiff1d(np.arange(robot.n_joints), self._sim)
        goal, zero = m.nq + m.nv, m.nq + m.nv + robot.n_joints
        self._q_from, self._dq_from = np.empty((2, robot.n_joints), dtype=int)
        self._q_from[self._sim], self._q_from[hands] = self._qadr, goal + hands
        self._dq_from[self._sim], self._dq_from[hands] = m.nq + self._vadr, zero

    def _place(self, z: float, pitch: float, q0: np.ndarray) -> None:
        d = self.data
        d.qpos[:3] = (0.0, 0.0, z)
        d.qpos[3:7] = (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)  # wxyz about y
        d.qpos[self._qadr] = q0[self._sim]
        d.qvel[:] = 0.0
        mujoco.mj_forward(self.model, d)

    def _motors(self, ref: np.ndarray, force: np.ndarray | None) -> None:
        self._ctrl[:] = ref
        if force is not None:
            self.model.actuator_forcerange[:, 0] = -force
            self.model.actuator_forcerange[:, 1] = force

    def _advance(self, k: int) -> None:
        m, d = self.model, self.data
        while k > 0:
            if self._push_steps > 0:
                n = min(k, self._push_steps)
                d.xfrc_applied[self._torso, :3] = self._push_force  # at the torso's CoM
                mujoco.mj_step(m, d, n)
                d.xfrc_applied[self._torso, :3] = 0.0
                self._push_steps -= n
            else:
                n = k
                mujoco.mj_step(m, d, n)
            k -= n

    def physics(self, n: int) -> None:
        mujoco.mj_step(self.model, self.data, n)

    def _base_state(self):
        m, d = self.model, self.data
        # mj_step leaves positions at the new time and the frames at the old: bring the frames
        # and velocities of the torso to the same instant as the joints
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comVel(m, d)
        pos, r = self._xpos.tolist(), self._xmat.copy()
        w, x, y, z = self._xquat.tolist()
        # the velocity at the torso frame's origin from cvel (rate; velocity at the subtree's
        # centre of mass), as mj_objectVelocity(XBODY, world frame) computes it, bit for bit,
        # without the cost of the call: v − (origin − com) × rate
        wx, wy, wz, lx, ly, lz = self._cvel.tolist()
        cx, cy, cz = self._com.tolist()
        dx, dy, dz = pos[0] - cx, pos[1] - cy, pos[2] - cz
        v = lx - (dy * wz - dz * wy), ly - (dz * wx - dx * wz), lz - (dx * wy - dy * wx)
        return pos, (x, y, z, w), r, imu_velocity(pos, r, pos, v, (wx, wy, wz), self.imu_offset)

    def _joints(self):
        # one gather per vector (numpy calls, not the maths, are the cost at this size)
        src = np.concatenate((self._qpos, self._qvel, self._goal, _ZERO))
        return src[self._q_from], src[self._dq_from]

    def _torques(self) -> np.ndarray:
        tau = np.zeros(self.robot.n_joints)  # the actuators are the simulated joints, in order
        tau[self._sim] = self.data.actuator_force
        return tau

    def _imu_angle(self) -> np.ndarray:
        # ZYX Euler angles, as PyBullet's getEulerFromQuaternion
        (r00, _, _), (r10, _, _), (r20, r21, r22) = self._state[2].tolist()
        return np.array([math.atan2(r21, r22), math.asin(max(-1.0, min(1.0, -r20))),
                         math.atan2(r10, r00)])

    def _contacts(self):
        # every contact is robot–floor (the robot does not collide with itself), the floor the
        # lower geom id: the robot's geom is geom[:, 1]; a handful: plain Python over lists
        c, link = self.data.contact, self._geom_link
        return [link[g] for (_, g), dist in zip(c.geom.tolist(), c.dist.tolist())
                if dist <= CONTACT_DISTANCE]
