closed_loop:
  - [end_left, end_right]
type: [3d]
name_mot: [motor_left, motor_right]
payload_frame: end_left
