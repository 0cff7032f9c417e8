# smaexp tune --study pi-thesis-rig-wide: best of 60 trials, trial 44
# mean rms_error = 0.553258 over 9 runs of experiments/thesis-rig/sine_pi.yaml
# include it at a spec's top level (include: FILE); the spec's own keys win, so leave these out
controller:
  kp: 20.865962319294738
  ki: 82474.32787067005
  kd: 1.6302441669768262
  derivative_tau: 0.02
