# The perfect-inverse floor (issue 9, error budget): the temperature command is the
# temperature at which the simulated wire's TRUE hysteresis, from its present state, gives the
# reference (smaexp.control.oracle), through the same inner temperature PID as step_kp.yaml.
# Simulation only (it reads the wire's hidden state); same reference, rig, seed and duration
# as step_pi.yaml. What it leaves is the temperature loop's and the sensors' share of the error.
name: step_oracle
description: "Perfect-inverse oracle (simulation only), step reference, the error budget floor"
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
  kind: inverse_oracle
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 1.6, ki: 0.5}   # the inverse controllers' inner loop (README tuning log, step 1)
