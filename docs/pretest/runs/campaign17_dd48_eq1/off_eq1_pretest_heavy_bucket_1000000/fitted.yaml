name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4669567974566154e-05, b: 0.12016065023662292}
    boom: {a: 1.0786517553691808e-05, b: -0.08835091331716252}
    stick: {a: -1.065829936588747e-05, b: 0.08725000716682418}
    bucket: {a: 1.6657516050475776e-05, b: -0.13644807016265975}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.4}
    boom: {delay_s: 0.2}
    stick: {delay_s: 0.2}
    bucket: {delay_s: 0.2}
- type: lag
  joints:
    swing: {tau_s: 0.15020294009291732}
    boom: {tau_s: 0.14991083761159182}
    stick: {tau_s: 0.15001308023400323}
    bucket: {tau_s: 0.14991760994689432}
- type: dead_zone
  joints:
    swing: {width: 0.22022497747046024}
    boom: {width: 0.15008276091963033}
    stick: {width: 0.18077751348559182}
    bucket: {width: 0.1999965241764467}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.8001550751875829}
    boom: {max_speed: 0.6274646837048228}
    stick: {max_speed: 0.632434121728721}
    bucket: {max_speed: 0.9993159086186292}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.99954207980903, gain_neg: 1.0}
    boom: {gain_pos: 0.571004059113807, gain_neg: 1.0}
    stick: {gain_pos: 1.3042713054938593, gain_neg: 1.0}
    bucket: {gain_pos: 1.1007018715845274, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: 6.1559753406566e-05, k_neg: 0.00040861500719298815}
    boom: {k_pos: 0.19706741653087842, k_neg: -0.07738333401754241}
    stick: {k_pos: 0.0031261454209485875, k_neg: 0.0022917674446292498}
    bucket: {k_pos: 0.05071536663966163, k_neg: 0.0503567760762293}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 200.79750858179617}
    boom: {lpm_per_rad_s: 699.957564249888}
    stick: {lpm_per_rad_s: 419.11606476651053}
    bucket: {lpm_per_rad_s: 179.50855114136553}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004916714337289107}
    boom: {std: 0.0009763899144325186}
    stick: {std: 0.0010067033236777407}
    bucket: {std: 0.000959342999068787}
