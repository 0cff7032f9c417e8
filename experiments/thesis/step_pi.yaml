# Thesis Ch. VI-B, step response (Fig. 32a): the regular PI position controller on the
# simulated thesis rig. A staircase of heating (up) and cooling (down) steps, 15 s per level
# so that the passive cooling (time constant about 5.5 s) can settle.
# Gains from the suite's search (benchmarks/tune_suite.py pi: kp {0.5..16} x ki {1..40} x
# kd {0, 0.2}, RMS error after 10 s, the same scoring as the adaptive controllers): kp 2,
# ki 5, kd 0 gives RMS 0.993 mm (kp 8, ki 20, kd 0.2 gave 1.86 mm: the derivative term on
# the LVDT slows the heating steps; kp 8, ki 20, kd 0: 1.04 mm).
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
  kp: 2.0
  ki: 5.0
  kd: 0.0
