name: sine_pi_thesis_rig
description: PI position control on the thesis rig, sinusoidal reference (thesis Fig. 33a, Table 4)
seed: 1
duration: 60
dt: 0.001
reference:
  kind: sine
  offset: 8.0
  amplitude: 4.0
  frequency_hz: 0.05
  phase_deg: -90
plant: {include: rig.yaml}   # the thesis rig (docs/thesis-rig.md)
controller:
  kind: pid_displacement
  kp: 2.0
  ki: 20.0
  kd: 0.0
  derivative_tau: 0.02
