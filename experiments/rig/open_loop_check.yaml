# First light on a new rig: a small open-loop voltage step, to check before any feedback that
# the drive heats the wire, the thermocouple reads the heating (up, in degC) and the LVDT the
# contraction (up positive, in mm). 1.5 V is about 0.4 A through the 1 ft, 0.012 in wire: it
# settles near 45 C, below the transformation (no stroke yet). Set plant.port to your board's port.
name: open_loop_check
description: open-loop 1.5 V step on a live rig (wiring and sensor check)
seed: 1
duration: 20
dt: 0.01
reference:
  kind: step
  initial: 0.0
  final: 1.5
  time: 2.0
plant:
  kind: serial
  port: /dev/ttyACM0
controller:
  kind: open_loop_voltage
  v_max: 2.0
safety:
  max_voltage_v: 2.0
  max_temperature_c: 60
  max_current_a: 0.8
  max_power_w: 2
  displacement_min_mm: -2
  displacement_max_mm: 18
