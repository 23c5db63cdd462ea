<?xml version="1.0"?>
<!-- A small 3-joint arm for the "your own robot" example: a yaw base joint and two pitch
     joints. The meshes are found through package:// paths: package "my_robot_description" is
     the folder two levels above this file (pass package_dirs=[its parent] when it is not).
     Inertias are those of solid boxes / cylinders of the given mass; SI units. -->
<robot name="my_robot">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00487" ixy="0" ixz="0" iyy="0.00487" iyz="0" izz="0.0064"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://my_robot_description/meshes/base.stl"/></geometry>
      <material name="grey"><color rgba="0.55 0.55 0.6 1"/></material>
    </visual>
  </link>

  <joint name="base_yaw" type="revolute">
    <parent link="base_link"/>
    <child link="turret"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="40.0" velocity="3.0"/>
  </joint>
  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00111" ixy="0" ixz="0" iyy="0.00111" iyz="0" izz="0.0018"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.05"/></geometry>
      <material name="dark"><color rgba="0.2 0.2 0.25 1"/></material>
    </visual>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="40.0" velocity="3.0"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.175 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00072" ixy="0" ixz="0" iyy="0.01261" iyz="0" izz="0.01261"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://my_robot_description/meshes/upper_arm.stl"/></geometry>
      <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
    </visual>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.35 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20.0" velocity="3.0"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.000213" ixy="0" ixz="0" iyy="0.006107" iyz="0" izz="0.006107"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://my_robot_description/meshes/forearm.stl"/></geometry>
      <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="forearm"/>
    <child link="tool"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00001" iyz="0" izz="0.00001"/>
    </inertial>
  </link>
</robot>
