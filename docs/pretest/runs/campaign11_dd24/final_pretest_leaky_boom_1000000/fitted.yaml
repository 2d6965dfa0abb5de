name: runs/c11/dd24_final_pretest_leaky_boom_1000000/round0.yaml+leak@boom,stick+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4637857706462636e-05, b: 0.11990406101363921}
    boom: {a: 9.310995224934408e-06, b: -0.07631513170059039}
    stick: {a: -1.180816835754681e-05, b: 0.09677489047978836}
    bucket: {a: 1.6663347690248076e-05, b: -0.13650328931981887}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.2998286855251959}
    boom: {delay_s: 0.1985744433344692}
    stick: {delay_s: 0.19962912998529325}
    bucket: {delay_s: 0.1999999869310591}
- type: lag
  joints:
    swing: {tau_s: 0.1499415071496979}
    boom: {tau_s: 0.15234532872236212}
    stick: {tau_s: 0.15036262608066162}
    bucket: {tau_s: 0.1497928729774483}
- type: dead_zone
  joints:
    swing: {width: 0.21983303617750666}
    boom: {width: 0.14875299738890232}
    stick: {width: 0.1803624175728103}
    bucket: {width: 0.19989568527055349}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.9010872625021968}
    boom: {max_speed: 0.5461347820947372}
    stick: {max_speed: 0.6978964879168524}
    bucket: {max_speed: 1.0003930815487163}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.999775602122012, gain_neg: 1.0}
    boom: {gain_pos: 0.8263847017181386, gain_neg: 1.0}
    stick: {gain_pos: 1.1718245332444188, gain_neg: 1.0}
    bucket: {gain_pos: 1.1969117124334385, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0004269321692085977, k_neg: -0.00047515497383908667}
    boom: {k_pos: 0.12115172171138217, k_neg: -0.05896508058988309}
    stick: {k_pos: -0.0011249293761957943, k_neg: -0.0021054170594167272}
    bucket: {k_pos: 0.04888190329012465, k_neg: 0.04954287053928996}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 200.35652086892244}
    boom: {lpm_per_rad_s: 699.2243580599745}
    stick: {lpm_per_rad_s: 419.1148008738572}
    bucket: {lpm_per_rad_s: 180.75284477236406}
- type: leak
  joints:
    boom: {drift: -0.0039521149039522824}
    stick: {drift: -0.003200065563712615}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004911671052390539}
    boom: {std: 0.0009741664484266959}
    stick: {std: 0.0010047112311957294}
    bucket: {std: 0.0009578147439605997}
