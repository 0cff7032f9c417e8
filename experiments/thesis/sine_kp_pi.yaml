# KP + PI (ours, issue 9.4) on the simulated Flexinol rig, sinusoid: the direct variant. The
# drive is the position PID's plus the heat-balance drive (eq. 33) of the inverse KP model's
# temperature T_ff = H^-1(r | the wire's history), faded out as |r - d| grows to 2 mm; the
# gap supervisor anticipates each turn of the reference (smaexp/control/gap.py). Model:
# models/inverse_kp_forc_k19.json (ident_kp_forc.yaml's first-order reversal curves on this
# rig, banded least squares: benchmarks/tune_kp_pi.py identify), fixed. Heat balance: Table
# 1's 3.96 ohm, m c from Table 1's geometry, tau from a cooling step test (tune_kp_pi.py cooling).
# Tuned by RMS after 10 s (log in README.md): stage 1 the PI's gains (kp 16, ki 40, kd 0.2)
# x ff_gain {0.25, 0.5, 1} x ff_fade_mm {0, 0.5, 2} x anticipate (18 runs), stage 2 kp, ki x
# {0.5..2} x kd {0, 0.2} (50 runs). Best: kp 32, ki 40, kd 0.2: 0.069 mm (max 0.29); PI
# (re-tuned with the same stage 2) 0.350. Cascade (9 runs): best 0.555.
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
  position_pid: {kp: 32.0, ki: 40.0, kd: 0.2, derivative_tau: 0.02}
  ff_gain: 1.0
  ff_fade_mm: 2.0
  anticipate: true
  heat_balance: {resistance_ohm: 3.96, heat_capacity_j_k: 0.1203, tau_s: 5.46, lead_s: 0.0}
  model_file: models/inverse_kp_forc_k19.json   # FORC identification on this rig (ident_kp_forc.yaml)
  K: 19
  adapt: false
  gamma: 0.0
  bounds: none
  adapt_range_mm: [0.5, 16.5]
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 1.6, ki: 0.5}
