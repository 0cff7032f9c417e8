# KP + PI (ours, issue 9.4) on the thesis rig, staircase: the direct variant (as
# sine_kp_pi.yaml: same model and heat balance; a staircase gives no warning, so there is
# nothing to anticipate). The feed-forward is bounded: a quarter of the heat-balance drive,
# faded out linearly as |r - d| grows to 2 mm, so a large step is the position PID's alone.
# Tuned by RMS after 10 s: stage 1 the PI's gains (kp 8, ki 40, kd 0.2) x ff_gain
# {0.25, 0.5, 1} x ff_fade_mm {0, 0.5, 2} (and a rest-on-the-cooling-side mode, since
# removed: it never won), stage 2 kp, ki x {0.5..2} x kd {0, 0.2} (50 runs): the PI's gains
# stayed best. 1.060 mm (max 8.05); PI 1.084. The step is cooling-limited and its score
# depends on the phase of the loops' limit cycle at the steps: over the staircase shifted by
# 0-3 s, KP + PI 1.05-1.26 mm, PI 1.08-1.51 (tune_kp_pi.py robust --rig thesis).
name: step_kp_pi_thesis_rig
description: KP + PI (ours) on the thesis rig, the adaptive inverse KP model as feed-forward plus a position loop, step reference
seed: 1
duration: 90
dt: 0.001
reference:
  kind: staircase
  levels: [2.0, 10.0, 4.0, 12.0, 6.0, 14.0]
  times: [5.0, 20.0, 35.0, 50.0, 65.0]
plant: {include: rig.yaml}   # the thesis rig (docs/thesis-rig.md)
controller:
  kind: inverse_kp_pi
  variant: direct
  position_pid: {kp: 8.0, ki: 40.0, kd: 0.2}
  ff_gain: 0.25
  ff_fade_mm: 2.0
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
