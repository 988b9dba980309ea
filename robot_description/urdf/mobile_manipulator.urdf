<?xml version="1.0"?>
<!--
  The 2-link planar mobile manipulator of Boukattaya, Mezghani & Damak, Tables 1 and 2.
  Every number and frame is explained in robot_description/README.md.
  Planar root: three 1-dof joints (x, y, yaw) so that q and q-dot are the paper's world-frame
  generalized coordinates. The platform frame sits at the platform's centre of mass (x_c, y_c),
  at axle height.
-->
<robot name="mm_lab_mobile_manipulator">
  <material name="platform_blue"><color rgba="0.16 0.42 0.78 1.0"/></material>
  <material name="deck_grey"><color rgba="0.78 0.80 0.83 1.0"/></material>
  <material name="tyre_black"><color rgba="0.12 0.12 0.13 1.0"/></material>
  <material name="spoke_yellow"><color rgba="0.98 0.78 0.10 1.0"/></material>
  <material name="link1_orange"><color rgba="0.95 0.49 0.13 1.0"/></material>
  <material name="link2_green"><color rgba="0.20 0.66 0.33 1.0"/></material>
  <material name="joint_grey"><color rgba="0.35 0.36 0.40 1.0"/></material>
  <material name="ee_red"><color rgba="0.86 0.15 0.18 1.0"/></material>

  <link name="world"/>
  <link name="base_x_link"/>
  <link name="base_y_link"/>

  <joint name="base_x" type="prismatic">
    <parent link="world"/>
    <child link="base_x_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="10"/>
  </joint>

  <joint name="base_y" type="prismatic">
    <parent link="base_x_link"/>
    <child link="base_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="10"/>
  </joint>

  <!-- z = r: the platform frame is at axle height, so the wheels touch the ground z = 0. -->
  <joint name="base_yaw" type="continuous">
    <parent link="base_y_link"/>
    <child link="platform"/>
    <origin xyz="0 0 0.0508" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!-- Platform: m_c = 17.25 kg, I_c = 0.297 kg m^2 about the vertical axis through its CoM. -->
  <link name="platform">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="17.25"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.297"/>
    </inertial>
    <visual name="chassis">
      <origin xyz="0.02 0 0.055" rpy="0 0 0"/>
      <geometry><box size="0.52 0.30 0.09"/></geometry>
      <material name="platform_blue"/>
    </visual>
    <visual name="deck">
      <origin xyz="0.02 0 0.1025" rpy="0 0 0"/>
      <geometry><box size="0.50 0.28 0.005"/></geometry>
      <material name="deck_grey"/>
    </visual>
    <visual name="axle">
      <origin xyz="-0.116 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.008" length="0.36"/></geometry>
      <material name="joint_grey"/>
    </visual>
    <visual name="arm_mount">
      <origin xyz="0.1 0 0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.04"/></geometry>
      <material name="joint_grey"/>
    </visual>
  </link>

  <!-- Right wheel at (-d, -b) from the CoM: d = 0.116 m, b = 0.364/2 = 0.182 m. -->
  <joint name="wheel_right_joint" type="continuous">
    <parent link="platform"/>
    <child link="wheel_right"/>
    <origin xyz="-0.116 -0.182 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="wheel_right">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.159"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0"/>
    </inertial>
    <visual name="tyre">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.0508" length="0.03"/></geometry>
      <material name="tyre_black"/>
    </visual>
    <visual name="spoke">
      <origin xyz="0 -0.017 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.004 0.014"/></geometry>
      <material name="spoke_yellow"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.0508" length="0.03"/></geometry>
    </collision>
  </link>

  <joint name="wheel_left_joint" type="continuous">
    <parent link="platform"/>
    <child link="wheel_left"/>
    <origin xyz="-0.116 0.182 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="wheel_left">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.159"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0"/>
    </inertial>
    <visual name="tyre">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.0508" length="0.03"/></geometry>
      <material name="tyre_black"/>
    </visual>
    <visual name="spoke">
      <origin xyz="0 0.017 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.004 0.014"/></geometry>
      <material name="spoke_yellow"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.0508" length="0.03"/></geometry>
    </collision>
  </link>

  <!-- Passive caster: drawn only, massless (the paper's model has no caster dynamics). -->
  <joint name="caster_joint" type="fixed">
    <parent link="platform"/>
    <child link="caster"/>
    <origin xyz="0.22 0 -0.0254" rpy="0 0 0"/>
  </joint>

  <link name="caster">
    <visual name="caster_ball">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0254"/></geometry>
      <material name="joint_grey"/>
    </visual>
  </link>

  <!-- Arm base L_a = 0.1 m ahead of the platform's CoM. theta_1 is relative to the platform. -->
  <joint name="arm_joint_1" type="revolute">
    <parent link="platform"/>
    <child link="link_1"/>
    <origin xyz="0.1 0 0.16" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="200" velocity="6"/>
  </joint>

  <!-- Link 1: L_1 = 0.514 m, CoM at L_c1 = 0.252 m, m_1 = 2.56 kg, I_1 = 0.148 kg m^2. -->
  <link name="link_1">
    <inertial>
      <origin xyz="0.252 0 0" rpy="0 0 0"/>
      <mass value="2.56"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.148"/>
    </inertial>
    <visual name="beam">
      <origin xyz="0.257 0 0" rpy="0 0 0"/>
      <geometry><box size="0.514 0.05 0.035"/></geometry>
      <material name="link1_orange"/>
    </visual>
    <visual name="shoulder">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.05"/></geometry>
      <material name="joint_grey"/>
    </visual>
  </link>

  <!-- theta_2 is relative to link 1. The elbow is raised 4 cm so link 2 passes over link 1. -->
  <joint name="arm_joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.514 0 0.04" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="200" velocity="6"/>
  </joint>

  <!-- Link 2: L_2 = 0.362 m, CoM at L_c2 = 0.243 m, m_2 = 1.07 kg, I_2 = 0.0228 kg m^2. -->
  <link name="link_2">
    <inertial>
      <origin xyz="0.243 0 0" rpy="0 0 0"/>
      <mass value="1.07"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.0228"/>
    </inertial>
    <visual name="beam">
      <origin xyz="0.181 0 0" rpy="0 0 0"/>
      <geometry><box size="0.362 0.04 0.03"/></geometry>
      <material name="link2_green"/>
    </visual>
    <visual name="elbow">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.045"/></geometry>
      <material name="joint_grey"/>
    </visual>
  </link>

  <joint name="ee_joint" type="fixed">
    <parent link="link_2"/>
    <child link="end_effector"/>
    <origin xyz="0.362 0 0" rpy="0 0 0"/>
  </joint>

  <link name="end_effector">
    <visual name="tool">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="ee_red"/>
    </visual>
  </link>
</robot>
