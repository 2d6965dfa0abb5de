name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0403960323763554e-05, b: 0.08521915711136202}
    boom: {a: 6.684512284513004e-06, b: -0.05476065626215096}
    stick: {a: -8.964475625505881e-06, b: 0.07343792273508384}
    bucket: {a: 1.2681692457566274e-05, b: -0.10387146390098814}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.3500761737684266}
    boom: {delay_s: 0.25088975968405397}
    stick: {delay_s: 0.2502736237143197}
    bucket: {delay_s: 0.24963135212199059}
- type: lag
  joints:
    swing: {tau_s: 0.2504740981046664}
    boom: {tau_s: 0.24893769405176042}
    stick: {tau_s: 0.24954475303012155}
    bucket: {tau_s: 0.25055417487154297}
- type: dead_zone
  joints:
    swing: {width: 0.22003154853515522}
    boom: {width: 0.15093767769767494}
    stick: {width: 0.1803534724782836}
    bucket: {width: 0.20030125510212698}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6391059967736316}
    boom: {max_speed: 0.39061983819768115}
    stick: {max_speed: 0.5318385360009635}
    bucket: {max_speed: 0.7605510050973944}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0001110493449001, gain_neg: 1.0}
    boom: {gain_pos: 0.8187326615181038, gain_neg: 1.0}
    stick: {gain_pos: 1.1734402563603836, gain_neg: 1.0}
    bucket: {gain_pos: 1.1987032405031537, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0003449868100863485, k_neg: -0.0005227166155499128}
    boom: {k_pos: 0.12132044046636965, k_neg: -0.047994152197111596}
    stick: {k_pos: -0.0012252928609198588, k_neg: -0.001551009348844762}
    bucket: {k_pos: 0.050391046784852726, k_neg: 0.050421432826188405}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 200.77309978345684}
    boom: {lpm_per_rad_s: 698.5886178755839}
    stick: {lpm_per_rad_s: 421.55604575183816}
    bucket: {lpm_per_rad_s: 179.83112408094883}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004646529407883422}
    boom: {std: 0.0009711546895018585}
    stick: {std: 0.0010225510617439435}
    bucket: {std: 0.0010035899117564755}
