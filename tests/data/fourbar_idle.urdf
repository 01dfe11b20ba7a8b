<?xml version="1.0"?>
<robot name="fourbar_idle">
  <link name="ground"/>
  <joint name="crank_joint" type="revolute">
    <parent link="ground"/><child link="crank"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="crank">
    <inertial><origin xyz="0.25 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <joint name="coupler_joint" type="revolute">
    <parent link="crank"/><child link="coupler"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="coupler">
    <inertial><origin xyz="0.3 0 0"/><mass value="0.4"/><inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.012"/></inertial>
  </link>
  <!-- the coupler's outer half turns about the coupler's own axis: an idle freedom (the loop point is on the axis) -->
  <joint name="spin_joint" type="revolute">
    <parent link="coupler"/><child link="coupler_outer"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="coupler_outer">
    <inertial><origin xyz="0.3 0 0"/><mass value="0.3"/><inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.009" iyz="0" izz="0.009"/></inertial>
  </link>
  <joint name="coupler_end_joint" type="fixed">
    <parent link="coupler_outer"/><child link="coupler_end"/><origin xyz="0.6 0 0" rpy="0 0 0"/>
  </joint>
  <link name="coupler_end"/>
  <joint name="rocker_joint" type="revolute">
    <parent link="ground"/><child link="rocker"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="rocker">
    <inertial><origin xyz="0 0.4 0"/><mass value="0.9"/><inertia ixx="0.05" ixy="0.001" ixz="0" iyy="0.002" iyz="0" izz="0.05"/></inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="rocker"/><child link="tip"/>
    <origin xyz="0 0.8 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
