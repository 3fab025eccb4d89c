<?xml version="1.0"?>
<!-- A 6-joint arm in ROS conventions for jaxocp's URDF tests (twin: arm6_ros_twin.xml). The
     package:// meshes do not exist: MuJoCo's URDF compiler drops visuals it cannot resolve. -->
<robot name="arm6_ros">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="5.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <visual><geometry><mesh filename="package://arm6_ros_description/meshes/base_link.stl"/></geometry></visual>
  </link>
  <link name="link1">
    <inertial><origin xyz="0 0 0.06" rpy="0 0 0"/><mass value="4"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.012"/></inertial>
    <visual><geometry><mesh filename="package://arm6_ros_description/meshes/link1.stl"/></geometry></visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="150" velocity="2"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.18 0 0.02" rpy="0 0 0"/><mass value="3.2"/>
      <inertia ixx="0.008" ixy="0.001" ixz="0" iyy="0.06" iyz="0" izz="0.058"/></inertial>
    <visual><geometry><mesh filename="package://arm6_ros_description/meshes/link2.stl"/></geometry></visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.12" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.2" upper="2.2" effort="150" velocity="2"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0.15 0 0.01" rpy="0 0 0"/><mass value="2.1"/>
      <inertia ixx="0.004" ixy="0" ixz="0.0005" iyy="0.03" iyz="0" izz="0.029"/></inertial>
    <visual><geometry><mesh filename="package://arm6_ros_description/meshes/link3.stl"/></geometry></visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="80" velocity="2.5"/>
    <dynamics damping="0.3" friction="0"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="1.2"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.0015"/></inertial>
    <visual><geometry><mesh filename="package://arm6_ros_description/meshes/link4.stl"/></geometry></visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0.35 0 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="30" velocity="3"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="link5">
    <inertial><origin xyz="0 0.02 0" rpy="0 0 0"/><mass value="0.9"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.0015" iyz="0" izz="0.002"/></inertial>
    <visual><geometry><mesh filename="package://arm6_ros_description/meshes/link5.stl"/></geometry></visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.1" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="30" velocity="3"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="link6">
    <inertial><origin xyz="0 0 0.02" rpy="0 0 0"/><mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0003"/></inertial>
    <visual><geometry><mesh filename="package://arm6_ros_description/meshes/link6.stl"/></geometry></visual>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0.08 0" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="20" velocity="3.5"/>
    <dynamics damping="0.05" friction="0"/>
  </joint>
  <link name="tool0"/>
  <joint name="flange" type="fixed"><parent link="link6"/><child link="tool0"/><origin xyz="0 0 0.05" rpy="0 0 0"/></joint>
</robot>
