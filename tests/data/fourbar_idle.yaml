# the four-bar of fourbar.yaml with a 3-D loop (a ball joint at the tip) and the coupler's outer
# half free to turn about the coupler's axis: one motor, mobility 2, one idle freedom (spin_joint)
closed_loop:
  - [coupler_end, tip]
type: [3d]
name_mot: [crank_joint]
home:
  crank_joint: 1.2
