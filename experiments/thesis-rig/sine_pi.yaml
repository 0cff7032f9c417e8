# Thesis Ch. VI-B, sinusoidal response (Fig. 33a, Table 4 "PI") on the thesis rig: the PI
# position controller (`pid_displacement`). Reference as experiments/thesis/sine_pi.yaml:
# 4-12 mm, 0.05 Hz, 60 s, from its trough.
# Gains tuned on this rig, scored by the RMS error after 10 s (benchmarks/tune_kp_pi.py,
# log in experiments/thesis-rig/README.md): stage 1 tune_suite's PI_AXES (kp {0.5..16} x
# ki {1..40} x kd {0, 0.2}, 72 runs), stage 2 kp, ki x {0.5, 0.71, 1, 1.41, 2} around the
# best x kd {0, 0.2} (50 runs), the same effort as KP + PI's. Best: kp 2, ki 20, kd 0:
# 0.233 mm (max 0.78); the Flexinol rig's kp 16, ki 40, kd 0.2: 0.295 mm.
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
