<?xml version="1.0"?>
<robot name="five_bar">
<link name="base"/>
<joint name="motor_left" type="revolute"><parent link="base"/><child link="prox_left"/><origin xyz="-0.15 0 0" rpy="0 0 1.9"/><axis xyz="0 0 1"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="prox_left"><inertial><origin xyz="0.125 0 0"/><mass value="0.2"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.0010416666666666667" iyz="0" izz="0.0010416666666666667"/></inertial></link>
<joint name="elbow_left" type="revolute"><parent link="prox_left"/><child link="dist_left"/><origin xyz="0.25 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="dist_left"><inertial><origin xyz="0.2 0 0"/><mass value="0.1"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.0013333333333333337" iyz="0" izz="0.0013333333333333337"/></inertial></link>
<joint name="end_left_joint" type="fixed"><parent link="dist_left"/><child link="end_left"/><origin xyz="0.4 0 0" rpy="0 0 0"/></joint>
<link name="end_left"/>
<joint name="motor_right" type="revolute"><parent link="base"/><child link="prox_right"/><origin xyz="0.15 0 0" rpy="0 0 1.2"/><axis xyz="0 0 1"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="prox_right"><inertial><origin xyz="0.125 0 0"/><mass value="0.2"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.0010416666666666667" iyz="0" izz="0.0010416666666666667"/></inertial></link>
<joint name="elbow_right" type="revolute"><parent link="prox_right"/><child link="dist_right"/><origin xyz="0.25 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="dist_right"><inertial><origin xyz="0.2 0 0"/><mass value="0.1"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.0013333333333333337" iyz="0" izz="0.0013333333333333337"/></inertial></link>
<joint name="end_right_joint" type="fixed"><parent link="dist_right"/><child link="end_right"/><origin xyz="0.4 0 0" rpy="0 0 0"/></joint>
<link name="end_right"/>
</robot>