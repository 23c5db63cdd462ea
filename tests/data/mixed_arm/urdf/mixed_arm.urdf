<?xml version="1.0"?>
<!-- Test robot: one joint of each supported kind (continuous, revolute, prismatic), a fixed
     tool frame, and a visual mesh found through a package:// path (package "mixed_arm" is the
     folder two levels above this file). Inertias are physical (solid boxes). -->
<robot name="mixed_arm">
  <link name="base">
    <visual>
      <geometry><mesh filename="package://mixed_arm/meshes/tetrahedron.stl"/></geometry>
    </visual>
  </link>
  <joint name="spin" type="continuous">
    <parent link="base"/>
    <child link="turret"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0030" ixy="0" ixz="0" iyy="0.0030" iyz="0" izz="0.0020"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://mixed_arm/meshes/tetrahedron.stl" scale="2 2 2"/></geometry>
    </visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="arm"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="40.0" velocity="3.0"/>
  </joint>
  <link name="arm">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0010" ixy="0" ixz="0" iyy="0.0255" iyz="0" izz="0.0255"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry>
    </visual>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="arm"/>
    <child link="carriage"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="0.3" effort="100.0" velocity="0.5"/>
  </joint>
  <link name="carriage">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0.1 0.2 0.3"/>
      <mass value="0.5"/>
      <inertia ixx="0.0004" ixy="0.00001" ixz="0" iyy="0.0006" iyz="0" izz="0.0008"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="carriage"/>
    <child link="tool"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
</robot>
