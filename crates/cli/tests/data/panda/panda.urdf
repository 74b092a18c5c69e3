<?xml version="1.0"?>
<!-- A seven-joint arm with a Franka Emika Panda's kinematics, written from
     Franka's published (Craig) DH parameters and joint limits, in the
     vendor's conventions: a world link, link frames coinciding in pairs
     (link1/link2 at the shoulder, link5/link6 at the wrist), meshes by
     package://, a flange link8 0.107 m past link7. -->
<robot name="panda">
  <link name="world"/>
  <link name="panda_link0"><visual><geometry><mesh filename="package://franka_description/meshes/visual/link0.dae"/></geometry></visual></link>
  <link name="panda_link1"><visual><geometry><mesh filename="package://franka_description/meshes/visual/link1.dae"/></geometry></visual></link>
  <link name="panda_link2"><visual><geometry><mesh filename="package://franka_description/meshes/visual/link2.dae"/></geometry></visual></link>
  <link name="panda_link3"><visual><geometry><mesh filename="package://franka_description/meshes/visual/link3.dae"/></geometry></visual></link>
  <link name="panda_link4"><visual><geometry><mesh filename="package://franka_description/meshes/visual/link4.dae"/></geometry></visual></link>
  <link name="panda_link5"><visual><geometry><mesh filename="package://franka_description/meshes/visual/link5.dae"/></geometry></visual></link>
  <link name="panda_link6"><visual><geometry><mesh filename="package://franka_description/meshes/visual/link6.dae"/></geometry></visual></link>
  <link name="panda_link7"><visual><geometry><mesh filename="package://franka_description/meshes/visual/link7.dae"/></geometry></visual></link>
  <link name="panda_link8"><visual><geometry><mesh filename="package://franka_description/meshes/visual/link8.dae"/></geometry></visual></link>
  <joint name="world_joint" type="fixed"><parent link="world"/><child link="panda_link0"/></joint>
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/><child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/><child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/><child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/><child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/><child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.61"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/><child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="87" velocity="2.61"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/><child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.61"/>
  </joint>
  <joint name="panda_joint8" type="fixed"><parent link="panda_link7"/><child link="panda_link8"/><origin xyz="0 0 0.107" rpy="0 0 0"/></joint>
</robot>
