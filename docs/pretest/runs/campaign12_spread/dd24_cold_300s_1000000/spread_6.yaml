name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0393944634145965e-05, b: 0.08513022348610194}
    boom: {a: 6.643953190146263e-06, b: -0.05444974569823331}
    stick: {a: -8.958454620137085e-06, b: 0.07337705881172767}
    bucket: {a: 1.2665973164588596e-05, b: -0.10374823774099406}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.3495074145316562}
    boom: {delay_s: 0.24915692802901843}
    stick: {delay_s: 0.2501972267436108}
    bucket: {delay_s: 0.24973178199632837}
- type: lag
  joints:
    swing: {tau_s: 0.2506021688807252}
    boom: {tau_s: 0.2498109527613985}
    stick: {tau_s: 0.2492775968414316}
    bucket: {tau_s: 0.24998578454279535}
- type: dead_zone
  joints:
    swing: {width: 0.21987305517421973}
    boom: {width: 0.14955038913150642}
    stick: {width: 0.18040298105653574}
    bucket: {width: 0.20039843807377114}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6393648611415091}
    boom: {max_speed: 0.3900905755493416}
    stick: {max_speed: 0.5312799011568311}
    bucket: {max_speed: 0.761265536092572}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.999942240591654, gain_neg: 1.0}
    boom: {gain_pos: 0.821531119399328, gain_neg: 1.0}
    stick: {gain_pos: 1.1736104163189325, gain_neg: 1.0}
    bucket: {gain_pos: 1.1983721517376746, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0013229974089220566, k_neg: -0.0012345649167854317}
    boom: {k_pos: 0.1208458052294226, k_neg: -0.05141897452472441}
    stick: {k_pos: -0.0016769790014251728, k_neg: -0.0018828800599948422}
    bucket: {k_pos: 0.04968491335886301, k_neg: 0.05007595411238725}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 196.91783245385062}
    boom: {lpm_per_rad_s: 703.5574430906548}
    stick: {lpm_per_rad_s: 419.46645290749956}
    bucket: {lpm_per_rad_s: 181.26737171275033}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004883617063517681}
    boom: {std: 0.0009866756658117146}
    stick: {std: 0.0009631435531030199}
    bucket: {std: 0.0010481501492566418}
