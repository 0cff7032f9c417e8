# smaexp tune --study kp-pi-thesis-rig-wide: best of 60 trials, trial 41
# mean rms_error = 0.484294 over 9 runs of experiments/thesis-rig/sine_kp_pi.yaml
# include it at a spec's top level (include: FILE); the spec's own keys win, so leave these out
controller:
  position_pid:
    kp: 7.507499355443715
    ki: 48829.428959492645
    kd: 0.8509219242949075
    derivative_tau: 0.02
  ff_gain: 1.1132366052616267
  ff_fade_mm: 2.7303602362357857
  anticipate: true
  anticipation_scale: 1.1420371864398575
  gap:
    rate_tau_s: 0.2633611511449844
    jump_mm_s: 65.94175145039137
    quiet_s: 0.5111481081683333
    moved_mm: 0.05349321091955406
    latch_max_s: 10.035029386334347
