closed_loop:
  - [rod_0_1_end, attach_0_1]
  - [rod_1_0_end, attach_1_0]
  - [rod_1_1_end, attach_1_1]
  - [rod_2_0_end, attach_2_0]
  - [rod_2_1_end, attach_2_1]
type: [3d, 3d, 3d, 3d, 3d]
name_mot: [motor_0, motor_1, motor_2]
joint_name: [rod_0_0_top, rod_0_1_top, rod_1_0_top, rod_1_1_top, rod_2_0_top, rod_2_1_top, platform_ball]
joint_type: [SPHERICAL, SPHERICAL, SPHERICAL, SPHERICAL, SPHERICAL, SPHERICAL, SPHERICAL]
home:
  motor_0: 0.6
  motor_1: 0.6
  motor_2: 0.6
payload_frame: platform
