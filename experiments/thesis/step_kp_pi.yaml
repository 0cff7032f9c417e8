# KP + PI (ours, issue 9.4) on the simulated Flexinol rig, staircase: the direct variant (as
# sine_kp_pi.yaml: same model and heat balance; nothing to anticipate on a staircase), the
# heat-balance drive at half weight beside the PI's own gains.
# Tuned by RMS after 10 s: stage 1 the PI's gains (kp 2, ki 5) x ff_gain {0.25, 0.5, 1} x
# ff_fade_mm {0, 0.5, 2} (and a rest-on-the-cooling-side mode, since removed: best 1.08),
# stage 2 kp, ki x {0.5..2} x kd {0, 0.2} (50 runs): the PI's gains stayed best. 0.989 mm
# (max 8.35); PI 0.993: a tie. The step is cooling-limited and its score depends on the phase
# of the loop's limit cycle across the gap at the steps: over the staircase shifted by 0-3 s,
# KP + PI 0.99-1.79 mm, PI 0.99-1.77 (tune_kp_pi.py robust). Cascade (9 runs): best 1.73.
name: step_kp_pi
description: KP + PI (ours), the adaptive inverse KP model as feed-forward plus a position loop, step reference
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
  kind: inverse_kp_pi
  variant: direct
  position_pid: {kp: 2.0, ki: 5.0, kd: 0.0}
  ff_gain: 0.5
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
