# smaexp tune --study kp-pi-flexinol-wide: best of 60 trials, trial 54
# mean rms_error = 0.283244 over 9 runs of experiments/thesis/sine_kp_pi.yaml
# include it at a spec's top level (include: FILE); the spec's own keys win, so leave these out
controller:
  position_pid:
    kp: 23.488525684840628
    ki: 132.26167207030153
    kd: 1.3619721798632296
    derivative_tau: 0.02
  ff_gain: 1.069420151645906
  ff_fade_mm: 1.9036445693220618
  anticipate: true
  anticipation_scale: 0.35818722742539866
  gap:
    rate_tau_s: 0.3265324219388863
    jump_mm_s: 337.32875182393917
    quiet_s: 1.851798985799026
    moved_mm: 0.04334804110811997
    latch_max_s: 7.597013930233649
