# The synthetic PWM rig of experiments/twin/README.md (not the thesis rig): a 1.2 m, 0.015 in
# NiTi wire against a bias spring, a 24 V PWM switch, its LVDT logged at 100 Hz.
# Closed loop: the rig's own PI position controller, which outputs a duty
# d = 0.02 e + 0.01 int(e) dt (e in mm), clipped to 0..0.2. In smaexp's terms a displacement PID
# in power mode (output V^2 = d supply_v^2, so gains x 24^2 = 576) with v_max = 24 sqrt(0.2).
name: rig-pid
description: the rig's PI controller tracking position steps
seed: 5
duration: 70
dt: 0.01
reference: {kind: staircase, levels: [2.0, 8.0, 14.0, 5.0, 11.0, 2.0], times: [5, 17, 29, 41, 53]}
plant:
  kind: simulated_wire
  wire: {diameter_mm: 0.381, length_mm: 1200.0, resistance_ohm_per_mm: 0.007874}
  thermal: {ambient_c: 22.0, h_w_m2k: 100.0}
  transformation: {as_c: 62.0, af_c: 76.0, ms_c: 55.0, mf_c: 43.0}
  stroke: {strain_max: 0.0141}
  load_g: 150.0
  spring: {rate_n_per_mm: 0.35, preload_n: 5.0}
  actuator: {kind: pwm, supply_v: 24.0}
  lvdt: {noise: 0.01, quantization: 0.001, offset: -0.6}
controller: {kind: pid_displacement, kp: 11.52, ki: 5.76, actuation: power, v_max: 10.733}
safety: {max_voltage_v: 24.0}
