# KP + PI (tuning in progress)
name: sine_kp_pi
description: KP + PI (ours), the adaptive inverse KP model as feed-forward plus a position loop, sinusoidal reference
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
  kind: inverse_kp_pi
  variant: direct
  position_pid: {kp: 2.0, ki: 5.0, kd: 0.0, derivative_tau: 0.02}
  ff_gain: 1.0
  ff_fade_mm: 0.0
  heat_balance: {resistance_ohm: 3.96, heat_capacity_j_k: 0.1203, tau_s: 5.46, lead_s: 0.0}
  model_file: models/inverse_kp_forc_k19.json   # FORC identification on this rig (ident_kp_forc.yaml)
  K: 19
  adapt: false
  gamma: 0.0
  bounds: none
  adapt_range_mm: [0.5, 16.5]
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 1.6, ki: 0.5}
