# The perfect inverse on the thesis rig (simulation only, smaexp/control/oracle.py): the
# temperature command is the one at which the wire's *true* hysteresis, from its present state,
# gives the reference, read through the thermocouple's static map (so it is in the units the
# inner loop regulates), then this rig's inner temperature PI. Its error is the temperature
# loop's and the sensors': the error budget's floor for the inverse controllers. Same
# reference, rig, seed and duration as step_kp_thesis.yaml.
name: step_oracle
description: Perfect inverse (oracle) through the inner temperature loop, step reference, thesis rig
seed: 1
duration: 90
dt: 0.001
reference:
  kind: staircase
  levels: [2.0, 10.0, 4.0, 12.0, 6.0, 14.0]
  times: [5.0, 20.0, 35.0, 50.0, 65.0]
plant: {include: rig.yaml}
controller:
  kind: inverse_oracle
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 0.24, ki: 0.04376}
