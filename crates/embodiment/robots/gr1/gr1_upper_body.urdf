<?xml version="1.0"?>
<!-- Fourier GR1 upper body (two 7-DoF arms; waist fixed) for a table-top
     setup, written for PhysicalAgent from the public description: joint order
     shoulder pitch, roll, yaw, elbow, wrist yaw, roll, pitch. Link lengths and
     limits are approximations of the vendor's model (the paper uses the GR1
     in simulation only); replace them with a calibrated URDF for a real one.
     Kinematics only. Joint zero: arms hanging straight down. -->
<robot name="gr1_upper_body">
  <link name="world"/>
  <link name="torso_link"/>
  <link name="head_camera_link"/>
  <link name="left_shoulder_pitch_link"/>
  <link name="left_shoulder_roll_link"/>
  <link name="left_shoulder_yaw_link"/>
  <link name="left_elbow_link"/>
  <link name="left_wrist_yaw_link"/>
  <link name="left_wrist_roll_link"/>
  <link name="left_wrist_pitch_link"/>
  <link name="left_hand_link"/>
  <link name="right_shoulder_pitch_link"/>
  <link name="right_shoulder_roll_link"/>
  <link name="right_shoulder_yaw_link"/>
  <link name="right_elbow_link"/>
  <link name="right_wrist_yaw_link"/>
  <link name="right_wrist_roll_link"/>
  <link name="right_wrist_pitch_link"/>
  <link name="right_hand_link"/>
  <!-- the upper body stands on the table -->
  <joint name="torso_mount" type="fixed">
    <parent link="world"/>
    <child link="torso_link"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/>
  </joint>
  <joint name="head_camera_joint" type="fixed">
    <parent link="torso_link"/>
    <child link="head_camera_link"/>
    <origin xyz="0.07 0 0.52" rpy="0 0 0"/>
  </joint>
  <!-- left arm -->
  <joint name="left_shoulder_pitch_joint" type="revolute">
    <parent link="torso_link"/>
    <child link="left_shoulder_pitch_link"/>
    <origin xyz="0 0.13 0.36" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.79" upper="1.92" effort="38.0" velocity="12.0"/>
  </joint>
  <joint name="left_shoulder_roll_joint" type="revolute">
    <parent link="left_shoulder_pitch_link"/>
    <child link="left_shoulder_roll_link"/>
    <origin xyz="0 0.06 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.57" upper="3.27" effort="38.0" velocity="12.0"/>
  </joint>
  <joint name="left_shoulder_yaw_joint" type="revolute">
    <parent link="left_shoulder_roll_link"/>
    <child link="left_shoulder_yaw_link"/>
    <origin xyz="0 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.97" upper="2.97" effort="30.0" velocity="12.0"/>
  </joint>
  <joint name="left_elbow_joint" type="revolute">
    <parent link="left_shoulder_yaw_link"/>
    <child link="left_elbow_link"/>
    <origin xyz="0 0 -0.13" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.27" upper="2.27" effort="30.0" velocity="12.0"/>
  </joint>
  <joint name="left_wrist_yaw_joint" type="revolute">
    <parent link="left_elbow_link"/>
    <child link="left_wrist_yaw_link"/>
    <origin xyz="0 0 -0.11" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.97" upper="2.97" effort="10.0" velocity="12.0"/>
  </joint>
  <joint name="left_wrist_roll_joint" type="revolute">
    <parent link="left_wrist_yaw_link"/>
    <child link="left_wrist_roll_link"/>
    <origin xyz="0 0 -0.11" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.96" upper="0.96" effort="5.0" velocity="12.0"/>
  </joint>
  <joint name="left_wrist_pitch_joint" type="revolute">
    <parent link="left_wrist_roll_link"/>
    <child link="left_wrist_pitch_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="5.0" velocity="12.0"/>
  </joint>
    <!-- the palm frame: z out of the hand (down at zero), y across it -->
  <joint name="left_hand_joint" type="fixed">
    <parent link="left_wrist_pitch_link"/>
    <child link="left_hand_link"/>
    <origin xyz="0 0 -0.05" rpy="3.141592653589793 0 0"/>
  </joint>
  <!-- right arm -->
  <joint name="right_shoulder_pitch_joint" type="revolute">
    <parent link="torso_link"/>
    <child link="right_shoulder_pitch_link"/>
    <origin xyz="0 -0.13 0.36" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.79" upper="1.92" effort="38.0" velocity="12.0"/>
  </joint>
  <joint name="right_shoulder_roll_joint" type="revolute">
    <parent link="right_shoulder_pitch_link"/>
    <child link="right_shoulder_roll_link"/>
    <origin xyz="0 -0.06 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.27" upper="0.57" effort="38.0" velocity="12.0"/>
  </joint>
  <joint name="right_shoulder_yaw_joint" type="revolute">
    <parent link="right_shoulder_roll_link"/>
    <child link="right_shoulder_yaw_link"/>
    <origin xyz="0 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.97" upper="2.97" effort="30.0" velocity="12.0"/>
  </joint>
  <joint name="right_elbow_joint" type="revolute">
    <parent link="right_shoulder_yaw_link"/>
    <child link="right_elbow_link"/>
    <origin xyz="0 0 -0.13" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.27" upper="2.27" effort="30.0" velocity="12.0"/>
  </joint>
  <joint name="right_wrist_yaw_joint" type="revolute">
    <parent link="right_elbow_link"/>
    <child link="right_wrist_yaw_link"/>
    <origin xyz="0 0 -0.11" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.97" upper="2.97" effort="10.0" velocity="12.0"/>
  </joint>
  <joint name="right_wrist_roll_joint" type="revolute">
    <parent link="right_wrist_yaw_link"/>
    <child link="right_wrist_roll_link"/>
    <origin xyz="0 0 -0.11" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.96" upper="0.96" effort="5.0" velocity="12.0"/>
  </joint>
  <joint name="right_wrist_pitch_joint" type="revolute">
    <parent link="right_wrist_roll_link"/>
    <child link="right_wrist_pitch_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="5.0" velocity="12.0"/>
  </joint>
    <!-- the palm frame: z out of the hand (down at zero), y across it -->
  <joint name="right_hand_joint" type="fixed">
    <parent link="right_wrist_pitch_link"/>
    <child link="right_hand_link"/>
    <origin xyz="0 0 -0.05" rpy="3.141592653589793 0 0"/>
  </joint>
</robot>
