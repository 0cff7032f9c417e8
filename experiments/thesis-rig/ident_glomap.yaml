# Thesis Ch. V-F on the thesis rig: identification of the GLO-MAP inverse networks with the
# thesis's settings: g11 displacement -> temperature (eq. 41) and g12 displacement rate ->
# temperature rate (eq. 42), one element with two nodes and the four Table 2 basis functions
# each (C has 8 entries, eq. 37, the thesis's same-x form), inputs scaled as in the thesis
# (displacement / 15 mm = its 1.5 cm; rate over [-100, 100] mm/s = its rate / 10 cm/s, signed),
# gains Gamma = 10 I and 0.15 I (eq. 40), no adaptation window, initial coefficients 0 (the
# thesis gives none). The thesis identified from one recorded data set (Fig. 22); here the
# same excitation and inner PI as ident_kp.yaml. `benchmarks/calibrate_thesis_rig.py models`
# copies the final networks to models/inverse_glomap_v_f.json and inverse_glomap_rate_v_f.json.
# Note: this rig's stroke (17.25 mm) passes the element's end (15 mm); the network clips.
name: ident_glomap
description: Ch. V-F identification of the GLO-MAP inverse networks on the thesis rig (gains 10 I, 0.15 I), 123 s
seed: 1
duration: 123
dt: 0.001
reference:
  kind: sum
  components:
  - {kind: ramp, initial: 20.0, final: 43.11, start: 0.0, end: 20.0}
  - {kind: sine_product, offset: 0.0, amplitude: 12.25, w1_rad_s: 0.39269908169872414,
     w2_rad_s: 0.6283185307179586, start: 20.0}
plant: {include: rig.yaml}   # the thesis rig (docs/thesis-rig.md)
controller:
  kind: identify_glomap
  n_elements: 1
  degree: 3
  input_range_mm: [0.0, 15.0]
  thesis_form: true
  gain: 10.0
  rate_model: true
  rate_range_mm_s: [-100.0, 100.0]
  rate_gain: 0.15
  temp_pid: {kp: 0.24, ki: 0.04376}
