# Thesis Ch. VI-B, sinusoidal response (Fig. 33a, Table 4 "PI"): the regular PI position
# controller on the simulated thesis rig (1 ft x 0.012 in Flexinol, 500 g load).
#
# Reference: a slow sinusoid inside the stroke (about 0-16.7 mm on this rig), 20 s period,
# 4-12 mm, starting at its trough so the run starts near rest.
# Gains (V/mm, V/(mm s), V s/mm): from a grid over kp in {0.2..32}, ki in {0.5..40},
# kd in {0, 0.2} on this spec, scored by the RMS error after the first 10 s (the comparison
# suite's tuning is in experiments/thesis/README.md). kd with a 20 ms filter damps the
# LVDT noise that a large kp would otherwise put on the drive.
# Retuned with the suite's search (benchmarks/tune_suite.py pi: kp {0.5..16} x ki {1..40} x
# kd {0, 0.2}, the same scoring as the adaptive controllers): kp 16, ki 40, kd 0.2 gives
# RMS 0.390 mm after 10 s (was 0.440 mm with kp 8, ki 20, kd 0.2).
# Refined as KP + PI was (benchmarks/tune_kp_pi.py pi-refine: kp, ki x {0.5, 0.71, 1, 1.41, 2}
# x kd {0, 0.2}, 50 runs): kp 32, ki 80, kd 0.2 gives 0.350 mm.
name: sine_pi
description: PI position control, sinusoidal reference (thesis Fig. 33a, Table 4)
seed: 1
duration: 60
dt: 0.001
reference:
  kind: sine
  offset: 8.0
  amplitude: 4.0
  frequency_hz: 0.05
  phase_deg: -90
plant:
  kind: simulated_wire
controller:
  kind: pid_displacement
  kp: 32.0
  ki: 80.0
  kd: 0.2
  derivative_tau: 0.02
