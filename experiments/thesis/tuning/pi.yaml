# smaexp tune --study pi-flexinol-wide2: best of 60 trials, trial 53
# mean rms_error = 0.286886 over 9 runs of experiments/thesis/sine_pi.yaml
# include it at a spec's top level (include: FILE); the spec's own keys win, so leave these out
controller:
  kp: 64.80515587051651
  ki: 394.0457627453249
  kd: 0.8909983286758715
  derivative_tau: 0.02
