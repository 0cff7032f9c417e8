# Thesis Ch. VI-B, step response (Fig. 32c): the adaptive inverse
# controller with the GLO-MAP orthogonal polynomial network (Ch. V-E..F) on the simulated
# thesis rig; same reference, rig, seed and duration as step_pi.yaml.
#
# displacement reference -> g11 (eq. 41, displacement -> temperature) -> temperature command
# -> inner PID temperature loop -> voltage; g11 adapts online from the measured (displacement,
# temperature) pairs (eqs. 38-40). The rate network g12 (eq. 42) is identified alongside and
# used in the command only if rate_lead_s > 0 (T_cmd += rate_lead_s g12(dr/dt)).
# TUNING: see the comments at controller below and experiments/thesis/README.md.
name: step_glomap
description: Adaptive inverse GLO-MAP control, step reference (thesis Fig. 32c)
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
  kind: inverse_glomap
  model_file: models/inverse_glomap.json    # from ident_glomap.yaml (Ch. V-F), refined online
  adapt: true
  gain: 10.0
  rate_model: true
  rate_range_mm_s: [-100.0, 100.0]
  rate_gain: 0.15
  rate_lead_s: 0.0
  adapt_range_mm: [0.5, 16.5]
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 1.6, ki: 0.5}
