# The perfect-inverse floor (issue 9, error budget): the temperature command is the
# temperature at which the simulated wire's TRUE hysteresis, from its present state, gives the
# reference (smaexp.control.oracle), through the same inner temperature PID as sine_kp.yaml.
# Simulation only (it reads the wire's hidden state); same reference, rig, seed and duration
# as sine_pi.yaml. What it leaves is the temperature loop's and the sensors' share of the error.
name: sine_oracle
description: "Perfect-inverse oracle (simulation only), sinusoidal reference, the error budget floor"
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
  kind: inverse_oracle
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 1.6, ki: 0.5}   # the inverse controllers' inner loop (README tuning log, step 1)
