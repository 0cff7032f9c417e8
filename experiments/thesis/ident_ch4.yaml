# Thesis Ch. IV-E simulation study (Figs. 11-16): identification of the direct inverse KP model
# of a KP hysteresis plant. Plant: KP model with N = 210 operators (K = 20) and ridge width
# a = 5 over 10-70 C (models/ch4_plant.json = smaexp.models.kp.thesis_ch4_plant(); the thesis
# does not list its weights, see thesis_ch4_plant_weights), driven here through the wire's heat
# balance (plant kind kp_wire). Input: eq. (27), u(t) = 45 + 25 sin(0.5 pi t) cos(0.8 pi t)
# (deg C), as the temperature command of the inner PID (the thesis fed it to the model
# directly; the pure model-to-model case is tests/test_kp.py's Ch. IV-E test). Ambient 10 C so
# that the wire can cool to eq. (27)'s 20 C minimum.
# Inverse model: N = 136 (K = 16), a = 0.066, input range 0.1-1.09 (plant output units, shown
# as "mm"), initial weights eq. (28), projection eq. (29), gamma = 20, 30 s. The identification
# error is model_error; the final weights (Fig. 15) are the run's models/inverse_kp.json.
name: ident_ch4
description: Ch. IV-E inverse KP identification of a KP plant (K=16, a=0.066, eq. 28 init, eq. 29 projection, gamma=20), 30 s
seed: 1
duration: 30
dt: 0.001
reference:
  kind: sine_product     # eq. (27)
  offset: 45.0
  amplitude: 25.0
  w1_rad_s: 1.5707963267948966
  w2_rad_s: 2.5132741228718345
plant:
  kind: kp_wire
  model_file: models/ch4_plant.json
  thermal: {ambient_c: 10.0}
controller:
  kind: identify_kp
  K: 16
  input_range_mm: [0.1, 1.09]
  a_mm: 0.066
  theta_init: eq28
  bounds: eq29
  gamma: 20.0
  temp_pid: {kp: 1.6, ki: 0.5}
