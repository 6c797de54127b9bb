<?xml version="1.0"?>
<!--
  Universal Robots UR5 (CB3), kinematic and inertial model for isocert.

  Geometry: the published UR DH parameters in the ROS-Industrial ur_description
  joint layout (same frame names and origins, so tool0 in base_link matches the
  test vectors in shared/reference/ur5.md). Masses: the published link masses;
  the moving mass (all links but base_link) is 16.99 kg.

  Inertias and centres of mass are NOT published by UR. Rule used here: each
  link's centre of mass is the centre of its main collision cylinder and its
  inertia is that of a solid cylinder of the link's mass and the cylinder's
  size (I_axis = m r^2 / 2, I_perp = m (3 r^2 + L^2) / 12). Plausible, not
  measured: do not use this file for dynamics identification.

  Collision shapes are cylinders that roughly enclose the real housings; the
  visual shapes are the same cylinders. Units: metres, radians, kilograms.

  Limits: +-2 pi on every joint but the elbow (+-pi, as in ur_description),
  3.15 rad/s (180 deg/s, the controller limit), torques 150 N m (base,
  shoulder, elbow) and 28 N m (wrists).
-->
<robot name="ur5">
  <material name="ur_grey">
    <color rgba="0.7 0.7 0.7 1.0"/>
  </material>
  <material name="ur_blue">
    <color rgba="0.35 0.55 0.8 1.0"/>
  </material>

  <!-- Fixed base: 4.0 kg, not part of the moving mass. -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.0425" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.00803333" ixy="0" ixz="0" iyy="0.00803333" iyz="0" izz="0.01125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0425" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.085"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0425" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.085"/></geometry>
    </collision>
  </link>

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.15"/>
  </joint>

  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.0102675" ixy="0" ixz="0" iyy="0.0102675" iyz="0" izz="0.00666"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.15"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0.07 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.08"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.15"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.07 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.08"/></geometry>
    </collision>
  </link>

  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0.13585 0" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.15"/>
  </joint>

  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0 0 0.2125" rpy="0 0 0"/>
      <mass value="8.393"/>
      <inertia ixx="0.132451" ixy="0" ixz="0" iyy="0.132451" iyz="0" izz="0.012237"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.2125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.054" length="0.425"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.14"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.2125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.054" length="0.425"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.14"/></geometry>
    </collision>
  </link>

  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.15"/>
  </joint>

  <link name="forearm_link">
    <inertial>
      <origin xyz="0 0 0.196125" rpy="0 0 0"/>
      <mass value="2.275"/>
      <inertia ixx="0.030321" ixy="0" ixz="0" iyy="0.030321" iyz="0" izz="0.00230344"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.196125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.39225"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.196125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.39225"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
    </collision>
  </link>

  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.39225" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.15"/>
  </joint>

  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 0.0465 0" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.00207992" ixy="0" ixz="0" iyy="0.00123424" iyz="0" izz="0.00207992"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0465 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0.0465 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </collision>
  </link>

  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0.093 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.15"/>
  </joint>

  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0 0.047325" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.00207992" ixy="0" ixz="0" iyy="0.00207992" iyz="0" izz="0.00123424"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.047325" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.047325" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </collision>
  </link>

  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.15"/>
  </joint>

  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0.0473 0" rpy="0 0 0"/>
      <mass value="0.1879"/>
      <inertia ixx="0.000142784" ixy="0" ixz="0" iyy="0.000132117" iyz="0" izz="0.000142784"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0473 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.07"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.0473 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.07"/></geometry>
    </collision>
  </link>

  <!-- Massless frames of ur_description: ee_link (x along the flange normal),
       tool0 (z along the flange normal, the ROS-Industrial tool flange) and
       base (the UR controller's base frame, turned by pi about z). -->
  <joint name="ee_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="ee_link"/>
    <origin xyz="0 0.0823 0" rpy="0 0 1.5707963267948966"/>
  </joint>

  <link name="ee_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>

  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0.0823 0" rpy="-1.5707963267948966 0 0"/>
  </joint>

  <link name="tool0">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>

  <joint name="base_link-base_fixed_joint" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>

  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
</robot>
