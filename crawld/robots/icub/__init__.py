"""The iCub (v2.5, the icub-models package's iCubGazeboV2_5): joints.py reads its joint table
from the URDF, prepare.py prepares the simulation model (fixed frames merged, true masses,
primitive collisions) into the user cache, kinematics.py its forward kinematics, posture.py
its crawl posture and rest keyframes, defaults.toml its own config defaults (the gait tuned
for it). ROBOT is what the rest of crawld sees of it (crawld.robots.get("icub")).
docs/icub.md says what was chosen and why."""

import numpy as np

from crawld import robots
from crawld.core.extended import ROLES
from crawld.robots.icub import joints, kinematics, posture, prepare

_LO, _HI, _VEL, _EFF = joints.arrays()
_INDEX = {n: i for i, n in enumerate(joints.NAMES)}
# The real iCub's inertial sensor on the waist (root_link): the "ems" board eb5's accelerometer
# and gyroscope (URDF sensors root_link_ems_acc_eb5 / _gyro_eb5), at this point of the prepared
# base frame (the URDF's root_link turned half a turn about z: x forward, y left).
IMU_FRAME = "root_link_ems_acc_eb5"
IMU_OFFSET = (-0.0493308, 0.0125771, -0.115691)


def _spawn(q0: np.ndarray) -> tuple[float, float]:
    return kinematics.spawn_pose_named(posture.named(q0))


ROBOT = robots.Robot(
    name="icub",
    names=joints.NAMES,
    lower=_LO,
    upper=_HI,
    velocity=_VEL,
    effort=_EFF,
    mirror=np.ones(len(joints.NAMES)),  # both sides turn the same sense (posture.py)
    main_joint=dict(joints.MAIN_JOINT),
    map_index=np.array([_INDEX[joints.ROLE_JOINTS[r][s]] for r in ROLES for s in range(2)],
                       dtype=np.int64),
    role_sign=np.array([joints.ROLE_SIGN[r][s] for r in ROLES for s in range(2)]),
    crawl_posture=posture.crawl(),
    rest=posture.rest(),
    getup=(),
    no_getup=posture.NO_GETUP,
    urdf=str(prepare.prepared()),
    mass_kg=33.06,  # the URDF's links' sum (tests/test_icub_model.py checks the prepared one)
    spawn_pose=_spawn,
    base_link="root_link",
    imu_offset=IMU_OFFSET,
    imu_frame=IMU_FRAME,
)
for a in (ROBOT.lower, ROBOT.upper, ROBOT.velocity, ROBOT.effort, ROBOT.mirror, ROBOT.map_index,
          ROBOT.crawl_posture, ROBOT.role_sign):
    a.flags.writeable = False
