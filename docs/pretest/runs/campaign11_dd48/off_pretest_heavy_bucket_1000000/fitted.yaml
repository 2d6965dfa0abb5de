name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4669567958231416e-05, b: 0.12016065009904188}
    boom: {a: 1.0786517550058906e-05, b: -0.0883509132883153}
    stick: {a: -1.0658299369612904e-05, b: 0.08725000718115276}
    bucket: {a: 1.665751604930117e-05, b: -0.13644807015621974}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.4}
    boom: {delay_s: 0.2}
    stick: {delay_s: 0.2}
    bucket: {delay_s: 0.2}
- type: lag
  joints:
    swing: {tau_s: 0.1502029401137006}
    boom: {tau_s: 0.1499108375950277}
    stick: {tau_s: 0.1500130802171684}
    bucket: {tau_s: 0.14991760994973252}
- type: dead_zone
  joints:
    swing: {width: 0.22022497757850445}
    boom: {width: 0.15008276091600664}
    stick: {width: 0.18077751350575585}
    bucket: {width: 0.19999652418246605}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.800155073971157}
    boom: {max_speed: 0.6274646835113225}
    stick: {max_speed: 0.6324341219732765}
    bucket: {max_speed: 0.999315908410977}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9995420817514036, gain_neg: 1.0}
    boom: {gain_pos: 0.5710040593011667, gain_neg: 1.0}
    stick: {gain_pos: 1.3042713049336216, gain_neg: 1.0}
    bucket: {gain_pos: 1.100701871850593, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: 6.155879547459644e-05, k_neg: 0.00040861132032207656}
    boom: {k_pos: 0.19706741645653345, k_neg: -0.07738333475213718}
    stick: {k_pos: 0.0031261445897272674, k_neg: 0.0022917688508254336}
    bucket: {k_pos: 0.05071536681072345, k_neg: 0.050356775877544405}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 200.79750859198225}
    boom: {lpm_per_rad_s: 699.9575643442403}
    stick: {lpm_per_rad_s: 419.1160648320095}
    bucket: {lpm_per_rad_s: 179.50855107794146}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004916714334128445}
    boom: {std: 0.0009763899144185419}
    stick: {std: 0.001006703323478191}
    bucket: {std: 0.0009593429990371119}
