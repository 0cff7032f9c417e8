# Thesis Ch. VI-B, step response (Fig. 32b): the adaptive inverse
# controller with the KP model (Figs. 19-20) on the simulated thesis rig; same reference, rig,
# seed and duration as step_pi.yaml.
#
# displacement reference -> inverse KP model (command memory driven by the reference) ->
# temperature command -> inner PID temperature loop -> voltage. The identification memory,
# sharing the weights, is driven by the measured displacement and adapts the weights from the
# measured temperature (eqs. 25-26 with projection).
# TUNING: see the comments at controller below and experiments/thesis/README.md.
name: step_kp
description: Adaptive inverse KP control, step reference (thesis Fig. 32b)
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
  kind: inverse_kp
  model_file: models/inverse_kp_vi_a.json   # from ident_kp.yaml (Ch. VI-A), refined online
  adapt: true
  gamma: 10.0
  bounds: nonnegative
  adapt_range_mm: [0.5, 16.5]
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 1.6, ki: 0.5}
