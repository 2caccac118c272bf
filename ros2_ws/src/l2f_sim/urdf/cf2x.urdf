<?xml version="1.0"?>
<!--
  Crazyflie 2.x quadrotor, X configuration, written for l2f_sim.

  Figures (documented with their sources in l2f_sim/params.py, CrazyflieParams):
    mass 0.027 kg; inertia diag(1.4e-5, 1.4e-5, 2.17e-5) kg m^2 about the centre of mass;
    arm 0.0397 m, so each rotor hub sits at 0.0397 / sqrt(2) = 0.028072 m along x and y;
    collision envelope: a cylinder of radius 0.06 m and height 0.025 m around the rotor discs.
  Frame: body x forward, y left, z up; the base-link origin is the centre of mass.
  The rotor links carry no mass; they mark the hub positions (rotor i of CrazyflieParams)
  and are merged into the base when loaded with URDF_MERGE_FIXED_LINKS.
  Thrust, rotor torques and aerodynamic effects are applied by l2f_sim, not by this file.
-->
<robot name="cf2x">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.027"/>
      <inertia ixx="1.4e-5" ixy="0" ixz="0" iyy="1.4e-5" iyz="0" izz="2.17e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.03 0.03 0.012"/>
      </geometry>
      <material name="dark_grey">
        <color rgba="0.2 0.2 0.2 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.025"/>
      </geometry>
    </collision>
  </link>

  <link name="rotor0_link">
    <inertial>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.0231348" length="0.002"/>
      </geometry>
      <material name="rotor_grey">
        <color rgba="0.6 0.6 0.6 0.6"/>
      </material>
    </visual>
  </link>
  <joint name="rotor0_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor0_link"/>
    <origin xyz="0.028072 -0.028072 0" rpy="0 0 0"/>
  </joint>

  <link name="rotor1_link">
    <inertial>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.0231348" length="0.002"/>
      </geometry>
      <material name="rotor_grey"/>
    </visual>
  </link>
  <joint name="rotor1_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor1_link"/>
    <origin xyz="-0.028072 -0.028072 0" rpy="0 0 0"/>
  </joint>

  <link name="rotor2_link">
    <inertial>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.0231348" length="0.002"/>
      </geometry>
      <material name="rotor_grey"/>
    </visual>
  </link>
  <joint name="rotor2_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor2_link"/>
    <origin xyz="-0.028072 0.028072 0" rpy="0 0 0"/>
  </joint>

  <link name="rotor3_link">
    <inertial>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.0231348" length="0.002"/>
      </geometry>
      <material name="rotor_grey"/>
    </visual>
  </link>
  <joint name="rotor3_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rotor3_link"/>
    <origin xyz="0.028072 0.028072 0" rpy="0 0 0"/>
  </joint>
</robot>
