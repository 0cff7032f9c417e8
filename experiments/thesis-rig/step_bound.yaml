# The fastest-cooling bound on the thesis rig (simulation only, smaexp/control/oracle.py
# FastestCoolingBound): full drive while the wire's true displacement is below the reference,
# 0 V while above. What the wire's own heating and passive cooling allow; the step table's bound. Same reference, rig, seed and duration as step_pi.yaml.
name: step_bound
description: Fastest-cooling bound (truth-fed bang-bang), step reference, thesis rig
seed: 1
duration: 90
dt: 0.001
reference:
  kind: staircase
  levels: [2.0, 10.0, 4.0, 12.0, 6.0, 14.0]
  times: [5.0, 20.0, 35.0, 50.0, 65.0]
plant: {include: rig.yaml}
controller:
  kind: bound_fastest_cooling
  v_max: 7.0
