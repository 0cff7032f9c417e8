# KP + PI (ours, issue 9.4) on the thesis rig, sinusoid: the direct variant. The drive is the
# position PID's plus the heat-balance drive (eq. 33) of the inverse KP model's temperature
# T_ff = H^-1(r | the wire's history); the gap supervisor anticipates each turn of the
# reference (smaexp/control/gap.py). Model: models/inverse_kp_forc_k19.json, identified on
# this rig (benchmarks/tune_kp_pi.py identify --rig thesis: experiments/thesis/
# ident_kp_forc.yaml's first-order reversal curves on rig.yaml's plant, measured displacement
# and thermocouple, banded least squares), used fixed. Heat balance: Table 1's 3.96 ohm, tau
# and m c from a cooling step test read through this rig's thermocouple (tune_kp_pi.py
# cooling --rig thesis: the junction reads half the excess and late).
# Tuned by RMS after 10 s (log in experiments/thesis-rig/README.md): stage 1 the PI's gains
# (kp 2, ki 20) x ff_gain {0.25, 0.5, 1} x ff_fade_mm {0, 0.5, 2} x anticipate (18 runs),
# stage 2 kp, ki x {0.5..2} x kd {0, 0.2} (50 runs). Best: kp 2, ki 40, ff_gain 1, no fade,
# anticipation: 0.045 mm (max 0.19); PI 0.233. Cascade (9 runs): best 0.471.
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
  position_pid: {kp: 2.0, ki: 40.0, kd: 0.0, derivative_tau: 0.02}
  ff_gain: 1.0
  ff_fade_mm: 0.0
  anticipate: true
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
