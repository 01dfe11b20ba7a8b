closed_loop:
  - [coupler_end, tip]
type: [6d]
name_mot: [crank_joint]
home:
  crank_joint: 1.2
