# KP + PI: draft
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
  position_pid: {kp: 16.0, ki: 40.0, kd: 0.2, derivative_tau: 0.02}
  heat_balance: {resistance_ohm: 3.96, heat_capacity_j_k: 0.1203, tau_s: 5.46, lead_s: 0.0}
  model_file: models/inverse_kp_ls_k19.json   # offline LS of ident_kp_eq29.yaml's data, K = 19
  adapt: true
  gamma: 30.0
  bounds: nonnegative
  adapt_range_mm: [0.5, 16.5]
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 1.6, ki: 0.5}
