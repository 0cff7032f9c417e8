# Thesis Ch. VI-A on the thesis rig: adaptive identification of the direct inverse KP model
# with the thesis's settings: K = 10 (VI-A a), ridge width a = 2 mm from eq. (43) (VI-A b),
# input range 0-18 mm (VI-A c), theta >= 0 with gamma = 10 (VI-A d), 123 s, no adaptation
# window; initial weights 0.1 (Table 3's column 10 still holds them: its operators never
# switch on below 18 mm).
#
# Excitation (the thesis does not give its own; our choice, docs/thesis-rig.md): the inner PI
# follows a measured-temperature reference shaped like eq. (27), 4x slower as in
# experiments/thesis/ident_kp.yaml, spanning this rig's steady reading of the stressed
# Mf - 3 C .. Af + 2 C (30.9-55.4 C), after a 20 s warm-up ramp from ambient. The inner PI:
# kp calibrated with the rig (benchmarks/calibrate_thesis_rig.py), ki = kp / 5.485 s (the
# wire's cooling time constant). `benchmarks/calibrate_thesis_rig.py models` runs this spec
# and copies its final model to models/inverse_kp_vi_a.json (Table 3's counterpart).
name: ident_kp
description: Ch. VI-A identification of the inverse KP model on the thesis rig (K=10, 0-18 mm, gamma=10, theta>=0), 123 s
seed: 1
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
  model_file: models/init_kp_0p1.json
  gamma: 10.0
  bounds: nonnegative
  temp_pid: {kp: 0.24, ki: 0.04376}
