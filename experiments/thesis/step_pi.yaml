# Thesis Ch. VI-B, step response (Fig. 32a): the regular PI position controller on the
# simulated thesis rig. A staircase of heating (up) and cooling (down) steps, 15 s per level
# so that the passive cooling (time constant about 5.5 s) can settle.
name: step_pi
description: PI position control, step reference (thesis Fig. 32a)
seed: 1
duration: 90
dt: 0.001
reference:
  kind: staircase
  levels: [2.0, 10.0, 4.0, 12.0, 6.0, 14.0]
  times: [5.0, 20.0, 35.0, 50.0, 65.0]
plant:
  kind: simulated_wire
controller:
  kind: pid_displacement
  kp: 8.0
  ki: 20.0
  kd: 0.2
  derivative_tau: 0.02
