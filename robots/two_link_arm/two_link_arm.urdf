<?xml version="1.0"?>
<!--
  Two-link planar arm of Example 2 (Eq. 48-49) of "Fixed-time sliding mode control with
  disturbance observer and variable exponent coefficient for nonlinear systems" (IJOCTA 2025).

  * Point masses at the link ends: m1 = 0.5 kg at l1 = 1 m on link 1, m2 = 1.5 kg at
    l2 = 0.8 m on link 2, with zero rotational inertia (Eq. 49 has no link inertia terms).
  * Links along +x, joint axes 0 -1 0, so a positive angle lifts the link from the horizontal
    towards +z; with gravity along -z this gives g1 = (m1 + m2) g l1 cos q1 + m2 g l2 cos(q1 + q2).
  * The joints are continuous: Example 2 gives no position, velocity or torque limits.
  * J1 = J2 = 5 kg m^2 are joint armature (rotor inertia, on the diagonal of M only), which a
    URDF cannot carry: they live in model.toml beside this file, with gravity = 9.8 m/s^2.
  * Visual geometry (for meshcat) only; the cylinders and spheres carry no mass.
-->
<robot name="two_link_arm">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link_blue"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="link_orange"><color rgba="0.90 0.50 0.15 1"/></material>
  <material name="mass_dark"><color rgba="0.15 0.15 0.15 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><box size="0.2 0.2 0.2"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="1.0"/></geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="mass_dark"/>
    </visual>
  </link>

  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.8"/></geometry>
      <material name="link_orange"/>
    </visual>
    <visual>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
      <material name="mass_dark"/>
    </visual>
  </link>

  <joint name="end_effector_joint" type="fixed">
    <parent link="link2"/>
    <child link="end_effector"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>

  <link name="end_effector"/>
</robot>
