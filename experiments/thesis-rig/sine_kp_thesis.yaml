# Thesis Ch. VI-B (Table 4 "KP model", Fig. 33b) on the thesis rig, with the thesis's own
# settings: the adaptive inverse KP controller (Figs. 19-20) started from the model the
# thesis-settings identification left after 123 s (ident_kp.yaml: K = 10, a from eq. (43),
# 0-18 mm, gamma 10, theta >= 0; models/inverse_kp_vi_a.json, the weights beside Table 3 in
# docs/thesis-rig.md), adapting on with gamma 10 and theta >= 0 and no adaptation window (the
# thesis names none). The inner temperature PI is this rig's (kp 0.24, ki 0.04376: its
# thermocouple lags 5 s, docs/thesis-rig.md). Nothing here was tuned.
# Ours, a fix the thesis is silent on: the command memory follows the measured displacement
# (command_history: wire, T_cmd = H^-1(r | the wire's history)); Fig. 20 read literally
# (command_history: reference) is the `KP model (reference history)` entry of suite.yaml.
# The reference is the Flexinol suite's (the thesis gives no amplitude or frequency).
name: sine_kp_thesis
description: Adaptive inverse KP control with the thesis's settings, sinusoidal reference, thesis rig (Table 4 "KP model")
seed: 1
duration: 60
dt: 0.001
reference:
  kind: sine
  offset: 8.0
  amplitude: 4.0
  frequency_hz: 0.05
  phase_deg: -90
plant: {include: rig.yaml}
controller:
  kind: inverse_kp
  model_file: models/inverse_kp_vi_a.json
  adapt: true
  gamma: 10.0
  bounds: nonnegative
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 0.24, ki: 0.04376}
