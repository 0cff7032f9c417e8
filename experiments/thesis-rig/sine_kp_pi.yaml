# KP + PI on the thesis rig (tuning in progress)
name: sine_kp_pi_thesis_rig
description: KP + PI (ours) on the thesis rig, the adaptive inverse KP model as feed-forward plus a position loop, sinusoidal reference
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
  kind: inverse_kp_pi
  variant: direct
  position_pid: {kp: 2.0, ki: 5.0, kd: 0.0, derivative_tau: 0.02}
  ff_gain: 1.0
  ff_fade_mm: 0.0
  # eq. (33) as the lab measures it with this rig's thermocouple (tune_kp_pi.py cooling --rig thesis)
  heat_balance: {resistance_ohm: 3.96, heat_capacity_j_k: 0.4203, tau_s: 9.28, lead_s: 0.0}
  model_file: models/inverse_kp_forc_k19.json   # FORC identification on this rig
  K: 19
  adapt: false
  gamma: 0.0
  bounds: none
  adapt_range_mm: [0.5, 16.5]
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 0.24, ki: 0.04376}   # this rig's inner PI (docs/thesis-rig.md)
