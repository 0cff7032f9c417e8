# Thesis Ch. VI-A, Fig. 29, on the thesis rig: the KP model identified by ident_kp.yaml "after
# 123 seconds" (models/inverse_kp_vi_a.json, made by `benchmarks/calibrate_thesis_rig.py
# models`), used *fixed* to predict the measured temperature from the measured displacement
# on the same excitation with another noise seed. Its prediction error is the run's
# model_error column (measured minus predicted temperature).
name: fixed_kp
description: Ch. VI-A Fig. 29 on the thesis rig, the fixed KP model after 123 s predicting the temperature
seed: 2
duration: 123
dt: 0.001
reference:
  kind: sum
  components:
  - {kind: ramp, initial: 20.0, final: 43.11, start: 0.0, end: 20.0}
  - {kind: sine_product, offset: 0.0, amplitude: 12.25, w1_rad_s: 0.39269908169872414,
     w2_rad_s: 0.6283185307179586, start: 20.0}
plant: {include: rig.yaml}   # the thesis rig (docs/thesis-rig.md)
controller:
  kind: identify_kp
  model_file: models/inverse_kp_vi_a.json
  adapt: false
  bounds: nonnegative
  temp_pid: {kp: 0.24, ki: 0.04376}
