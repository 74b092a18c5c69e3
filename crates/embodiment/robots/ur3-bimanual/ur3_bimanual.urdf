<?xml version="1.0"?>
<!-- Two UR3 (CB3) arms on 5 cm pedestals, 0.5 m apart, written from the vendor's
     published DH table: each link frame is the DH frame of the joint before it,
     so forward kinematics equals the DH chain. Kinematics only (the embedded
     world draws and collides capsules between the link frames). -->
<robot name="ur3_bimanual">
  <link name="world"/>
  <link name="head_camera_mount"/>
  <joint name="head_camera_fixed" type="fixed">
    <parent link="world"/>
    <child link="head_camera_mount"/>
    <origin xyz="-0.32 0 0.72" rpy="0 0 0"/>
  </joint>
  <!-- left arm -->
  <link name="left_base_link"/>
  <link name="left_shoulder_link"/>
  <link name="left_upper_arm_link"/>
  <link name="left_forearm_link"/>
  <link name="left_wrist_1_link"/>
  <link name="left_wrist_2_link"/>
  <link name="left_wrist_3_link"/>
  <link name="left_tool0"/>
  <joint name="left_mount" type="fixed">
    <parent link="world"/>
    <child link="left_base_link"/>
    <origin xyz="0 0.25 0.05" rpy="0 0 3.141592653589793"/>
  </joint>
  <joint name="left_shoulder_pan" type="revolute">
    <parent link="left_base_link"/>
    <child link="left_shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="56" velocity="3.141592653589793"/>
  </joint>
  <joint name="left_shoulder_lift" type="revolute">
    <parent link="left_shoulder_link"/>
    <child link="left_upper_arm_link"/>
    <origin xyz="0 0 0.1519" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="56" velocity="3.141592653589793"/>
  </joint>
  <joint name="left_elbow" type="revolute">
    <parent link="left_upper_arm_link"/>
    <child link="left_forearm_link"/>
    <origin xyz="-0.24365 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="28" velocity="3.141592653589793"/>
  </joint>
  <joint name="left_wrist_1" type="revolute">
    <parent link="left_forearm_link"/>
    <child link="left_wrist_1_link"/>
    <origin xyz="-0.21325 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="12" velocity="6.283185307179586"/>
  </joint>
  <joint name="left_wrist_2" type="revolute">
    <parent link="left_wrist_1_link"/>
    <child link="left_wrist_2_link"/>
    <origin xyz="0 0 0.11235" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="12" velocity="6.283185307179586"/>
  </joint>
  <joint name="left_wrist_3" type="revolute">
    <parent link="left_wrist_2_link"/>
    <child link="left_wrist_3_link"/>
    <origin xyz="0 0 0.08535" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="12" velocity="6.283185307179586"/>
  </joint>
  <!-- the flange: z along the tool -->
  <joint name="left_flange" type="fixed">
    <parent link="left_wrist_3_link"/>
    <child link="left_tool0"/>
    <origin xyz="0 0 0.0819" rpy="0 0 0"/>
  </joint>
  <!-- right arm -->
  <link name="right_base_link"/>
  <link name="right_shoulder_link"/>
  <link name="right_upper_arm_link"/>
  <link name="right_forearm_link"/>
  <link name="right_wrist_1_link"/>
  <link name="right_wrist_2_link"/>
  <link name="right_wrist_3_link"/>
  <link name="right_tool0"/>
  <joint name="right_mount" type="fixed">
    <parent link="world"/>
    <child link="right_base_link"/>
    <origin xyz="0 -0.25 0.05" rpy="0 0 3.141592653589793"/>
  </joint>
  <joint name="right_shoulder_pan" type="revolute">
    <parent link="right_base_link"/>
    <child link="right_shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="56" velocity="3.141592653589793"/>
  </joint>
  <joint name="right_shoulder_lift" type="revolute">
    <parent link="right_shoulder_link"/>
    <child link="right_upper_arm_link"/>
    <origin xyz="0 0 0.1519" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="56" velocity="3.141592653589793"/>
  </joint>
  <joint name="right_elbow" type="revolute">
    <parent link="right_upper_arm_link"/>
    <child link="right_forearm_link"/>
    <origin xyz="-0.24365 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="28" velocity="3.141592653589793"/>
  </joint>
  <joint name="right_wrist_1" type="revolute">
    <parent link="right_forearm_link"/>
    <child link="right_wrist_1_link"/>
    <origin xyz="-0.21325 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="12" velocity="6.283185307179586"/>
  </joint>
  <joint name="right_wrist_2" type="revolute">
    <parent link="right_wrist_1_link"/>
    <child link="right_wrist_2_link"/>
    <origin xyz="0 0 0.11235" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="12" velocity="6.283185307179586"/>
  </joint>
  <joint name="right_wrist_3" type="revolute">
    <parent link="right_wrist_2_link"/>
    <child link="right_wrist_3_link"/>
    <origin xyz="0 0 0.08535" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="12" velocity="6.283185307179586"/>
  </joint>
  <!-- the flange: z along the tool -->
  <joint name="right_flange" type="fixed">
    <parent link="right_wrist_3_link"/>
    <child link="right_tool0"/>
    <origin xyz="0 0 0.0819" rpy="0 0 0"/>
  </joint>
</robot>
