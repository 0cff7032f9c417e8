# Thesis Ch. VI-B, step response (Fig. 32a) on the thesis rig: the PI position controller.
# Staircase as experiments/thesis/step_pi.yaml (2/10/4/12/6/14 mm, 15 s a level, 90 s).
# Gains tuned on this rig as sine_pi.yaml's (stage 1 PI_AXES, 72 runs; stage 2 kp, ki x
# {0.5..2} x kd {0, 0.2}, 50 runs): kp 8, ki 40, kd 0.2 (unfiltered): 1.084 mm (max 8.06).
# The step score depends on where the loop's limit cycle across the hysteresis gap is when a
# step comes: the same gains with a 20 ms derivative filter give 1.73 mm, and the staircase
# shifted by 0.5-3 s gives 1.10-1.51 mm (tune_kp_pi.py robust --rig thesis).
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
