# Thesis Ch. VI-B (Fig. 32c, the step response) on the thesis rig, with the thesis's own
# settings: the adaptive inverse GLO-MAP controller (Ch. V-E..F) started from the networks the
# thesis-settings identification left after 123 s (ident_glomap.yaml: one element, degree 3,
# eq. (37)'s same-x form, displacement / 15 mm, Gamma = 10 I for g11 and 0.15 I for the rate
# network g12; models/inverse_glomap_v_f.json), adapting on with the same gains and no
# adaptation window. The command is g11(r): the rate network g12 identifies alongside but is
# not in the command (Ch. V-F/G say how g12 is identified, eq. (42) and Fig. 24, not that it
# enters the command: "the main interest is the displacement"). Inner PI: this rig's.
# Nothing here was tuned. The staircase is the Flexinol suite's step_pi.yaml.
name: step_glomap_thesis
description: Adaptive inverse GLO-MAP control with the thesis's settings, step reference, thesis rig (Fig. 32c)
seed: 1
duration: 90
dt: 0.001
reference:
  kind: staircase
  levels: [2.0, 10.0, 4.0, 12.0, 6.0, 14.0]
  times: [5.0, 20.0, 35.0, 50.0, 65.0]
plant: {include: rig.yaml}
controller:
  kind: inverse_glomap
  model_file: models/inverse_glomap_v_f.json
  adapt: true
  gain: 10.0
  rate_model: true
  rate_range_mm_s: [-100.0, 100.0]
  rate_gain: 0.15
  rate_lead_s: 0.0
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 0.24, ki: 0.04376}
