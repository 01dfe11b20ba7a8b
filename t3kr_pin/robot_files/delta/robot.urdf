<?xml version="1.0"?>
<robot name="delta">
<link name="base"/>
<joint name="motor_0" type="revolute"><parent link="base"/><child link="arm_0"/><origin xyz="0.2 0.0 0" rpy="0 0 0.0"/><axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="arm_0"><inertial><origin xyz="0.15 0 0"/><mass value="0.3"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.00225" iyz="0" izz="0.00225"/></inertial></link>
<joint name="rod_0_0_top" type="revolute"><parent link="arm_0"/><child link="rod_0_0"/><origin xyz="0.3 0.04 0" rpy="0 1.5707963267948966 0"/><axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="rod_0_0"><inertial><origin xyz="0.3 0 0"/><mass value="0.05"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.0014999999999999998" iyz="0" izz="0.0014999999999999998"/></inertial></link>
<joint name="rod_0_0_end_joint" type="fixed"><parent link="rod_0_0"/><child link="rod_0_0_end"/><origin xyz="0.6 0 0" rpy="0 0 0"/></joint>
<link name="rod_0_0_end"/>
<joint name="rod_0_1_top" type="revolute"><parent link="arm_0"/><child link="rod_0_1"/><origin xyz="0.3 -0.04 0" rpy="0 1.5707963267948966 0"/><axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="rod_0_1"><inertial><origin xyz="0.3 0 0"/><mass value="0.05"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.0014999999999999998" iyz="0" izz="0.0014999999999999998"/></inertial></link>
<joint name="rod_0_1_end_joint" type="fixed"><parent link="rod_0_1"/><child link="rod_0_1_end"/><origin xyz="0.6 0 0" rpy="0 0 0"/></joint>
<link name="rod_0_1_end"/>
<joint name="motor_1" type="revolute"><parent link="base"/><child link="arm_1"/><origin xyz="-0.09999999999999996 0.17320508075688776 0" rpy="0 0 2.0943951023931953"/><axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="arm_1"><inertial><origin xyz="0.15 0 0"/><mass value="0.3"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.00225" iyz="0" izz="0.00225"/></inertial></link>
<joint name="rod_1_0_top" type="revolute"><parent link="arm_1"/><child link="rod_1_0"/><origin xyz="0.3 0.04 0" rpy="0 1.5707963267948966 0"/><axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="rod_1_0"><inertial><origin xyz="0.3 0 0"/><mass value="0.05"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.0014999999999999998" iyz="0" izz="0.0014999999999999998"/></inertial></link>
<joint name="rod_1_0_end_joint" type="fixed"><parent link="rod_1_0"/><child link="rod_1_0_end"/><origin xyz="0.6 0 0" rpy="0 0 0"/></joint>
<link name="rod_1_0_end"/>
<joint name="rod_1_1_top" type="revolute"><parent link="arm_1"/><child link="rod_1_1"/><origin xyz="0.3 -0.04 0" rpy="0 1.5707963267948966 0"/><axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="rod_1_1"><inertial><origin xyz="0.3 0 0"/><mass value="0.05"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.0014999999999999998" iyz="0" izz="0.0014999999999999998"/></inertial></link>
<joint name="rod_1_1_end_joint" type="fixed"><parent link="rod_1_1"/><child link="rod_1_1_end"/><origin xyz="0.6 0 0" rpy="0 0 0"/></joint>
<link name="rod_1_1_end"/>
<joint name="motor_2" type="revolute"><parent link="base"/><child link="arm_2"/><origin xyz="-0.10000000000000009 -0.17320508075688767 0" rpy="0 0 4.1887902047863905"/><axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="arm_2"><inertial><origin xyz="0.15 0 0"/><mass value="0.3"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.00225" iyz="0" izz="0.00225"/></inertial></link>
<joint name="rod_2_0_top" type="revolute"><parent link="arm_2"/><child link="rod_2_0"/><origin xyz="0.3 0.04 0" rpy="0 1.5707963267948966 0"/><axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="rod_2_0"><inertial><origin xyz="0.3 0 0"/><mass value="0.05"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.0014999999999999998" iyz="0" izz="0.0014999999999999998"/></inertial></link>
<joint name="rod_2_0_end_joint" type="fixed"><parent link="rod_2_0"/><child link="rod_2_0_end"/><origin xyz="0.6 0 0" rpy="0 0 0"/></joint>
<link name="rod_2_0_end"/>
<joint name="rod_2_1_top" type="revolute"><parent link="arm_2"/><child link="rod_2_1"/><origin xyz="0.3 -0.04 0" rpy="0 1.5707963267948966 0"/><axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="rod_2_1"><inertial><origin xyz="0.3 0 0"/><mass value="0.05"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="0.0014999999999999998" iyz="0" izz="0.0014999999999999998"/></inertial></link>
<joint name="rod_2_1_end_joint" type="fixed"><parent link="rod_2_1"/><child link="rod_2_1_end"/><origin xyz="0.6 0 0" rpy="0 0 0"/></joint>
<link name="rod_2_1_end"/>
<joint name="platform_ball" type="revolute"><parent link="rod_0_0_end"/><child link="platform"/><origin xyz="0 0 0" rpy="0 -2.1707963267948966 0"/><axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="100" velocity="100"/></joint>
<link name="platform_body"><inertial><origin xyz="0 0 0"/><mass value="0.2"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0002"/></inertial></link>
<link name="platform"/>
<joint name="platform_centre" type="fixed"><parent link="platform"/><child link="platform_body"/><origin xyz="-0.05 -0.04 0" rpy="0 0 0"/></joint>
<joint name="attach_0_1_joint" type="fixed"><parent link="platform_body"/><child link="attach_0_1"/><origin xyz="0.05 -0.04 0.0" rpy="0 0 0"/></joint>
<link name="attach_0_1"/>
<joint name="attach_1_0_joint" type="fixed"><parent link="platform_body"/><child link="attach_1_0"/><origin xyz="-0.05964101615137754 0.02330127018922195 0.0" rpy="0 0 0"/></joint>
<link name="attach_1_0"/>
<joint name="attach_1_1_joint" type="fixed"><parent link="platform_body"/><child link="attach_1_1"/><origin xyz="0.009641016151377555 0.06330127018922194 0.0" rpy="0 0 0"/></joint>
<link name="attach_1_1"/>
<joint name="attach_2_0_joint" type="fixed"><parent link="platform_body"/><child link="attach_2_0"/><origin xyz="0.009641016151377517 -0.06330127018922194 0.0" rpy="0 0 0"/></joint>
<link name="attach_2_0"/>
<joint name="attach_2_1_joint" type="fixed"><parent link="platform_body"/><child link="attach_2_1"/><origin xyz="-0.05964101615137756 -0.0233012701892219 0.0" rpy="0 0 0"/></joint>
<link name="attach_2_1"/>
</robot>