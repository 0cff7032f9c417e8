name: step_pi_thesis_rig
description: PI position control on the thesis rig, step reference (thesis Fig. 32a)
seed: 1
duration: 90
dt: 0.001
reference:
  kind: staircase
  levels: [2.0, 10.0, 4.0, 12.0, 6.0, 14.0]
  times: [5.0, 20.0, 35.0, 50.0, 65.0]
plant: {include: rig.yaml}   # the thesis rig (docs/thesis-rig.md)
controller:
  kind: pid_displacement
  kp: 8.0
  ki: 40.0
  kd: 0.2
  derivative_tau: 0.02
