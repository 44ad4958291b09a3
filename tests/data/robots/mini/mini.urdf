<?xml version="1.0"?>
<!-- crawld tests: a small second robot, 13 joints, legs first, limits of its own
     (tests/data/robots/mini/__init__.py reads its joint table from here). -->
<robot name="mini">
  <link name="torso"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.08 0.12 0.2"/></geometry></visual></link>
  <link name="LHipRoll_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="LHipRoll" type="revolute"><parent link="torso"/><child link="LHipRoll_link"/><origin xyz="0 0.04 -0.08" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.3" upper="0.7" velocity="4.0" effort="3.0"/></joint>
  <link name="LHipPitch_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="LHipPitch" type="revolute"><parent link="LHipRoll_link"/><child link="LHipPitch_link"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.4" upper="0.4" velocity="6.0" effort="3.0"/></joint>
  <link name="LKneePitch_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="LKneePitch" type="revolute"><parent link="LHipPitch_link"/><child link="LKneePitch_link"/><origin xyz="0 0 -0.09" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.05" upper="2.0" velocity="6.0" effort="3.0"/></joint>
  <link name="RHipRoll_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="RHipRoll" type="revolute"><parent link="torso"/><child link="RHipRoll_link"/><origin xyz="0 -0.04 -0.08" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.7" upper="0.3" velocity="4.0" effort="3.0"/></joint>
  <link name="RHipPitch_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="RHipPitch" type="revolute"><parent link="RHipRoll_link"/><child link="RHipPitch_link"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.4" upper="0.4" velocity="6.0" effort="3.0"/></joint>
  <link name="RKneePitch_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="RKneePitch" type="revolute"><parent link="RHipPitch_link"/><child link="RKneePitch_link"/><origin xyz="0 0 -0.09" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.05" upper="2.0" velocity="6.0" effort="3.0"/></joint>
  <link name="LShoulderPitch_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="LShoulderPitch" type="revolute"><parent link="torso"/><child link="LShoulderPitch_link"/><origin xyz="0 0.08 0.08" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.0" upper="2.0" velocity="7.0" effort="1.2"/></joint>
  <link name="LShoulderRoll_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="LShoulderRoll" type="revolute"><parent link="LShoulderPitch_link"/><child link="LShoulderRoll_link"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-0.3" upper="1.2" velocity="7.0" effort="1.2"/></joint>
  <link name="LElbowRoll_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="LElbowRoll" type="revolute"><parent link="LShoulderRoll_link"/><child link="LElbowRoll_link"/><origin xyz="0.09 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1.5" upper="-0.03" velocity="7.0" effort="1.2"/></joint>
  <link name="RShoulderPitch_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="RShoulderPitch" type="revolute"><parent link="torso"/><child link="RShoulderPitch_link"/><origin xyz="0 -0.08 0.08" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.0" upper="2.0" velocity="7.0" effort="1.2"/></joint>
  <link name="RShoulderRoll_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="RShoulderRoll" type="revolute"><parent link="RShoulderPitch_link"/><child link="RShoulderRoll_link"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1.2" upper="0.3" velocity="7.0" effort="1.2"/></joint>
  <link name="RElbowRoll_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="RElbowRoll" type="revolute"><parent link="RShoulderRoll_link"/><child link="RElbowRoll_link"/><origin xyz="0.09 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="0.03" upper="1.5" velocity="7.0" effort="1.2"/></joint>
  <link name="HeadPitch_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial><visual><geometry><box size="0.03 0.03 0.08"/></geometry></visual></link>
  <joint name="HeadPitch" type="revolute"><parent link="torso"/><child link="HeadPitch_link"/><origin xyz="0 0 0.12" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.6" upper="0.5" velocity="7.0" effort="1.2"/></joint>
</robot>
