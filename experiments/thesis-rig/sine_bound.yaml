# The fastest-cooling bound on the thesis rig (simulation only, smaexp/control/oracle.py
# FastestCoolingBound): full drive while the wire's true displacement is below the reference,
# 0 V while above. What the wire's own heating and passive cooling allow; the sensitivity
# table's bound (suite.yaml). Same reference, rig, seed and duration as sine_pi.yaml.
name: sine_bound
description: Fastest-cooling bound (truth-fed bang-bang), sinusoidal reference, thesis rig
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
  kind: bound_fastest_cooling
  v_max: 7.0
