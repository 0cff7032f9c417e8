# The synthetic PWM rig of experiments/twin/README.md (not the thesis rig): a 1.2 m, 0.015 in
# NiTi wire against a bias spring, a 24 V PWM switch, its LVDT logged at 100 Hz.
name: rig-ramps
description: open-loop duty ramp 0 -> 0.2 -> 0 (identification run)
seed: 1
duration: 70
dt: 0.01
reference:
  kind: sum
  components:
    - {kind: ramp, initial: 0.0, final: 0.2, start: 5, end: 27}
    - {kind: ramp, initial: 0.0, final: -0.2, start: 38, end: 60}
plant:
  kind: simulated_wire
  wire: {diameter_mm: 0.381, length_mm: 1200.0, resistance_ohm_per_mm: 0.007874}
  thermal: {ambient_c: 22.0, h_w_m2k: 100.0}
  transformation: {as_c: 62.0, af_c: 76.0, ms_c: 55.0, mf_c: 43.0}
  stroke: {strain_max: 0.0141}
  load_g: 150.0
  spring: {rate_n_per_mm: 0.35, preload_n: 5.0}
  actuator: {kind: pwm, supply_v: 24.0}
  lvdt: {noise: 0.01, quantization: 0.001, offset: -0.4}
controller: {kind: open_loop_duty}
safety: {max_voltage_v: 24.0}
