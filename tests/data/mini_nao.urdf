<?xml version="1.0"?>
<!-- Small NAO-named test robot: joint names and axes as the NAO, simple shapes. -->
<robot name="mini_nao">
  <link name="torso">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><box size="0.1 0.14 0.2"/></geometry></visual>
  </link>
  <link name="Neck">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="Head">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><sphere radius="0.065"/></geometry></visual>
  </link>
  <link name="LShoulder">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><cylinder radius="0.025" length="0.105"/></geometry></visual>
  </link>
  <link name="RShoulder">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><cylinder radius="0.025" length="0.105"/></geometry></visual>
  </link>
  <link name="LForeArm">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><cylinder radius="0.02" length="0.1"/></geometry></visual>
  </link>
  <link name="RForeArm">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><cylinder radius="0.02" length="0.1"/></geometry></visual>
  </link>
  <link name="LThigh">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><cylinder radius="0.03" length="0.1"/></geometry></visual>
  </link>
  <link name="RThigh">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><cylinder radius="0.03" length="0.1"/></geometry></visual>
  </link>
  <link name="LTibia">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><cylinder radius="0.026" length="0.1"/></geometry></visual>
  </link>
  <link name="RTibia">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><cylinder radius="0.026" length="0.1"/></geometry></visual>
  </link>
  <joint name="HeadYaw" type="revolute">
    <parent link="torso"/><child link="Neck"/>
    <origin xyz="0 0 0.1265" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.0857" upper="2.0857" effort="1.5" velocity="7"/>
  </joint>
  <joint name="HeadPitch" type="revolute">
    <parent link="Neck"/><child link="Head"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.672" upper="0.5149" effort="1.5" velocity="7"/>
  </joint>
  <joint name="LShoulderPitch" type="revolute">
    <parent link="torso"/><child link="LShoulder"/>
    <origin xyz="0 0.098 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0857" upper="2.0857" effort="1.5" velocity="7"/>
  </joint>
  <joint name="LElbowRoll" type="revolute">
    <parent link="LShoulder"/><child link="LForeArm"/>
    <origin xyz="0.105 0.015 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5446" upper="-0.0349" effort="1.5" velocity="7"/>
  </joint>
  <joint name="RShoulderPitch" type="revolute">
    <parent link="torso"/><child link="RShoulder"/>
    <origin xyz="0 -0.098 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0857" upper="2.0857" effort="1.5" velocity="7"/>
  </joint>
  <joint name="RElbowRoll" type="revolute">
    <parent link="RShoulder"/><child link="RForeArm"/>
    <origin xyz="0.105 -0.015 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0.0349" upper="1.5446" effort="1.5" velocity="7"/>
  </joint>
  <joint name="LHipPitch" type="revolute">
    <parent link="torso"/><child link="LThigh"/>
    <origin xyz="0 0.05 -0.085" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.535889" upper="0.48409" effort="1.5" velocity="7"/>
  </joint>
  <joint name="LKneePitch" type="revolute">
    <parent link="LThigh"/><child link="LTibia"/>
    <origin xyz="0 0 -0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.092346" upper="2.112528" effort="1.5" velocity="7"/>
  </joint>
  <joint name="RHipPitch" type="revolute">
    <parent link="torso"/><child link="RThigh"/>
    <origin xyz="0 -0.05 -0.085" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.535889" upper="0.48409" effort="1.5" velocity="7"/>
  </joint>
  <joint name="RKneePitch" type="revolute">
    <parent link="RThigh"/><child link="RTibia"/>
    <origin xyz="0 0 -0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.103083" upper="2.120198" effort="1.5" velocity="7"/>
  </joint>
</robot>
