# The perfect inverse on the thesis rig (simulation only, smaexp/control/oracle.py): the
# temperature command is the one at which the wire's *true* hysteresis, from its present state,
# gives the reference, read through the thermocouple's static map (so it is in the units the
# inner loop regulates), then this rig's inner temperature PI. Its error is the temperature
# loop's and the sensors': the error budget's floor for the inverse controllers. Same
# reference, rig, seed and duration as sine_kp_thesis.yaml.
name: sine_oracle
description: Perfect inverse (oracle) through the inner temperature loop, sinusoidal reference, thesis rig
seed: 1
duration: 60
dt: 0.001
reference:
  kind: sine
  offset: 8.0
  amplitude: 4.0
  frequency_hz: 0.05
  phase_deg: -90
plant: {include: rig.yaml}
controller:
  kind: inverse_oracle
  max_temperature_cmd_c: 100.0
  temp_pid: {kp: 0.24, ki: 0.04376}
