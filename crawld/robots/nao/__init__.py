"""The NAO H25 V5: joints.py is the one source of truth for its joint names, order and limits,
posture.py its crawl posture and the rest / get-up keyframes, kinematics.py its forward
kinematics (contacts.py: where it touches the floor, compiled for the odometry), urdfgen.py
writes description/nao.urdf from those. ROBOT is what the rest of crawld sees of it
(crawld.robots.get("nao"))."""

from crawld import robots
from crawld.robots.nao import contacts, joints, kinematics, posture

ROBOT = robots.Robot(
    name="nao",
    names=joints.NAMES,
    lower=joints.LOWER,
    upper=joints.UPPER,
    velocity=joints.VELOCITY,
    effort=joints.EFFORT,
    mirror=joints.MIRROR,
    main_joint=dict(joints.MAIN_JOINT),
    map_index=robots.map_index(joints.NAMES),
    crawl_posture=posture.crawl(),
    rest=posture.resolved(posture.REST),
    getup=posture.resolved(posture.GETUP),
    urdf=joints.urdf_path(),
    mass_kg=joints.TOTAL_MASS_KG,
    spawn_pose=kinematics.spawn_pose,  # fists and knee pads on the plane
    base_link="torso",
    imu_offset=(-0.008, 0.00606, 0.027),  # V5 URDF ImuTorsoAccelerometer_frame
    imu_frame="ImuTorsoAccelerometer_frame",
    contact_points=contacts.contact_points,  # the fist and knee-pad spheres, for odometry
    contact_names=contacts.NAMES,
    contact_cells=("LArm", "RArm", "LLeg", "RLeg"),
    contact_radii=tuple(float(r) for r in contacts.RADII),
)
for a in (ROBOT.lower, ROBOT.upper, ROBOT.velocity, ROBOT.effort, ROBOT.mirror, ROBOT.map_index,
          ROBOT.crawl_posture):
    a.flags.writeable = False  # shared by every user of the robot: nobody may change them
