# Thesis Ch. VI-B, sinusoidal response (Fig. 33b, Table 4 "KP model"): the adaptive inverse
# controller with the KP model (Figs. 19-20) on the simulated thesis rig; same reference, rig,
# seed and duration as sine_pi.yaml.
#
# displacement reference -> inverse KP model (command memory driven by the reference) ->
# temperature command -> inner PID temperature loop -> voltage. The identification memory,
# sharing the weights, is driven by the measured displacement and adapts the weights from the
# measured temperature (eqs. 25-26 with projection).
# TUNING: see the comments at controller below and experiments/thesis/README.md.
name: sine_kp
description: Adaptive inverse KP control, sinusoidal reference (thesis Fig. 33b, Table 4)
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
  kind: inverse_kp
  model_file: models/inverse_kp_vi_a.json   # from ident_kp.yaml (Ch. VI-A), refined online
  adapt: true
  gamma: 10.0
  bounds: nonnegative
  adapt_range_mm: [0.5, 16.5]
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 1.6, ki: 0.5}
