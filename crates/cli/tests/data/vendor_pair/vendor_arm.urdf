<?xml version="1.0"?>
<!-- A 6-DoF arm as vendors publish it: a world link, meshes by package://,
     transmissions and gazebo tags, a continuous base joint without limits,
     and a tool frame whose x axis points along the tool. -->
<robot name="vendor_arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <link name="world"/>
  <link name="base_link">
    <visual><geometry><mesh filename="package://vendor_arm_description/meshes/base.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://vendor_arm_description/meshes/base.stl"/></geometry></collision>
    <inertial><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="shoulder_link"><visual><geometry><mesh filename="package://vendor_arm_description/meshes/shoulder.dae" scale="0.001 0.001 0.001"/></geometry></visual></link>
  <link name="upper_arm_link"/><link name="forearm_link"/><link name="wrist_link"/>
  <link name="wrist_roll_link"/><link name="flange"/><link name="tool0"/>
  <joint name="world_joint" type="fixed"><parent link="world"/><child link="base_link"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/></joint>
  <joint name="base_yaw" type="continuous"><parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="shoulder_pitch" type="revolute"><parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="20" velocity="2"/>
    <dynamics damping="0.1" friction="0.0"/></joint>
  <joint name="elbow_pitch" type="revolute"><parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="0 0 0.26" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="10" velocity="2"/></joint>
  <joint name="wrist_pitch" type="revolute"><parent link="forearm_link"/><child link="wrist_link"/>
    <origin xyz="0 0 0.24" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="5" velocity="3"/></joint>
  <joint name="wrist_roll" type="revolute"><parent link="wrist_link"/><child link="wrist_roll_link"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-2.6" upper="2.6" effort="5" velocity="3"/></joint>
  <joint name="wrist_yaw" type="revolute"><parent link="wrist_roll_link"/><child link="flange"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="5" velocity="3"/></joint>
  <!-- The vendor's tool frame: x along the tool, as ROS-Industrial's tool0. -->
  <joint name="flange_tool0" type="fixed"><parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 0"/></joint>
  <transmission name="base_yaw_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="base_yaw"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="base_yaw_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <gazebo reference="base_link"><material>Gazebo/Grey</material></gazebo>
  <gazebo><plugin name="gazebo_ros_control" filename="libgazebo_ros_control.so"/></gazebo>
</robot>
