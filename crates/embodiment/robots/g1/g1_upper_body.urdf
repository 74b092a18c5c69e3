<?xml version="1.0"?>
<!-- Unitree G1 upper body (waist and two 7-DoF arms) for a table-top setup,
     written for PhysicalAgent from the public specifications: joint order,
     axes and limits as the vendor publishes them (arm limits exactly; waist
     limits and link offsets approximate the vendor's model to a few
     millimetres). The hands are modelled as parallel grippers in the
     embodiment file. Kinematics only: the embedded world draws and collides
     capsules between the link frames. Joint zero: arms hanging, forearms
     pointing forward. -->
<robot name="g1_upper_body">
  <link name="world"/>
  <link name="pelvis"/>
  <link name="waist_yaw_link"/>
  <link name="waist_roll_link"/>
  <link name="torso_link"/>
  <link name="head_camera_link"/>
  <link name="left_shoulder_pitch_link"/>
  <link name="left_shoulder_roll_link"/>
  <link name="left_shoulder_yaw_link"/>
  <link name="left_elbow_link"/>
  <link name="left_wrist_roll_link"/>
  <link name="left_wrist_pitch_link"/>
  <link name="left_wrist_yaw_link"/>
  <link name="left_hand_link"/>
  <link name="right_shoulder_pitch_link"/>
  <link name="right_shoulder_roll_link"/>
  <link name="right_shoulder_yaw_link"/>
  <link name="right_elbow_link"/>
  <link name="right_wrist_roll_link"/>
  <link name="right_wrist_pitch_link"/>
  <link name="right_wrist_yaw_link"/>
  <link name="right_hand_link"/>
  <!-- the upper body stands on the table, pelvis 4 cm above its top -->
  <joint name="pelvis_mount" type="fixed">
    <parent link="world"/>
    <child link="pelvis"/>
    <origin xyz="0.08 0 0.01" rpy="0 0 0"/>
  </joint>
  <joint name="waist_yaw_joint" type="revolute">
    <parent link="pelvis"/>
    <child link="waist_yaw_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.618" upper="2.618" effort="88.0" velocity="32.0"/>
  </joint>
  <joint name="waist_roll_joint" type="revolute">
    <parent link="waist_yaw_link"/>
    <child link="waist_roll_link"/>
    <origin xyz="-0.004 0 0.035" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.52" upper="0.52" effort="35.0" velocity="30.0"/>
  </joint>
  <joint name="waist_pitch_joint" type="revolute">
    <parent link="waist_roll_link"/>
    <child link="torso_link"/>
    <origin xyz="0 0 0.019" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.52" upper="0.52" effort="35.0" velocity="30.0"/>
  </joint>
  <!-- the head camera (an RGB-D camera above the chest) -->
  <joint name="head_camera_joint" type="fixed">
    <parent link="torso_link"/>
    <child link="head_camera_link"/>
    <origin xyz="0.06 0 0.43" rpy="0 0 0"/>
  </joint>
  <!-- left arm: vendor indices 15-21 -->
  <joint name="left_shoulder_pitch_joint" type="revolute">
    <parent link="torso_link"/>
    <child link="left_shoulder_pitch_link"/>
    <origin xyz="0.004 0.1 0.238" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0892" upper="2.6704" effort="25.0" velocity="37.0"/>
  </joint>
  <joint name="left_shoulder_roll_joint" type="revolute">
    <parent link="left_shoulder_pitch_link"/>
    <child link="left_shoulder_roll_link"/>
    <origin xyz="0 0.038 -0.014" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5882" upper="2.2515" effort="25.0" velocity="37.0"/>
  </joint>
  <joint name="left_shoulder_yaw_joint" type="revolute">
    <parent link="left_shoulder_roll_link"/>
    <child link="left_shoulder_yaw_link"/>
    <origin xyz="0 0.006 -0.103" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.618" upper="2.618" effort="25.0" velocity="37.0"/>
  </joint>
  <joint name="left_elbow_joint" type="revolute">
    <parent link="left_shoulder_yaw_link"/>
    <child link="left_elbow_link"/>
    <origin xyz="0.016 0 -0.081" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0472" upper="2.0944" effort="25.0" velocity="37.0"/>
  </joint>
  <joint name="left_wrist_roll_joint" type="revolute">
    <parent link="left_elbow_link"/>
    <child link="left_wrist_roll_link"/>
    <origin xyz="0.1 0.002 -0.01" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.9722" upper="1.9722" effort="25.0" velocity="37.0"/>
  </joint>
  <joint name="left_wrist_pitch_joint" type="revolute">
    <parent link="left_wrist_roll_link"/>
    <child link="left_wrist_pitch_link"/>
    <origin xyz="0.038 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6144" upper="1.6144" effort="5.0" velocity="22.0"/>
  </joint>
  <joint name="left_wrist_yaw_joint" type="revolute">
    <parent link="left_wrist_pitch_link"/>
    <child link="left_wrist_yaw_link"/>
    <origin xyz="0.046 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6144" upper="1.6144" effort="5.0" velocity="22.0"/>
  </joint>
    <!-- the palm frame: z out of the hand, y across it (the fingers close along y) -->
  <joint name="left_hand_joint" type="fixed">
    <parent link="left_wrist_yaw_link"/>
    <child link="left_hand_link"/>
    <origin xyz="0.04 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
  <!-- right arm: vendor indices 22-28 -->
  <joint name="right_shoulder_pitch_joint" type="revolute">
    <parent link="torso_link"/>
    <child link="right_shoulder_pitch_link"/>
    <origin xyz="0.004 -0.1 0.238" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0892" upper="2.6704" effort="25.0" velocity="37.0"/>
  </joint>
  <joint name="right_shoulder_roll_joint" type="revolute">
    <parent link="right_shoulder_pitch_link"/>
    <child link="right_shoulder_roll_link"/>
    <origin xyz="0 -0.038 -0.014" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.2515" upper="1.5882" effort="25.0" velocity="37.0"/>
  </joint>
  <joint name="right_shoulder_yaw_joint" type="revolute">
    <parent link="right_shoulder_roll_link"/>
    <child link="right_shoulder_yaw_link"/>
    <origin xyz="0 -0.006 -0.103" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.618" upper="2.618" effort="25.0" velocity="37.0"/>
  </joint>
  <joint name="right_elbow_joint" type="revolute">
    <parent link="right_shoulder_yaw_link"/>
    <child link="right_elbow_link"/>
    <origin xyz="0.016 0 -0.081" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0472" upper="2.0944" effort="25.0" velocity="37.0"/>
  </joint>
  <joint name="right_wrist_roll_joint" type="revolute">
    <parent link="right_elbow_link"/>
    <child link="right_wrist_roll_link"/>
    <origin xyz="0.1 -0.002 -0.01" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.9722" upper="1.9722" effort="25.0" velocity="37.0"/>
  </joint>
  <joint name="right_wrist_pitch_joint" type="revolute">
    <parent link="right_wrist_roll_link"/>
    <child link="right_wrist_pitch_link"/>
    <origin xyz="0.038 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6144" upper="1.6144" effort="5.0" velocity="22.0"/>
  </joint>
  <joint name="right_wrist_yaw_joint" type="revolute">
    <parent link="right_wrist_pitch_link"/>
    <child link="right_wrist_yaw_link"/>
    <origin xyz="0.046 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6144" upper="1.6144" effort="5.0" velocity="22.0"/>
  </joint>
    <!-- the palm frame: z out of the hand, y across it (the fingers close along y) -->
  <joint name="right_hand_joint" type="fixed">
    <parent link="right_wrist_yaw_link"/>
    <child link="right_hand_link"/>
    <origin xyz="0.04 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
