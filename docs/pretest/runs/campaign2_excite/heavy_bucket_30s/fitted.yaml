name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.2249919030667454e-05, b: 0.1003115164454638}
    boom: {a: 7.910001599189308e-06, b: -0.06482481448738048}
    stick: {a: -1.0474819001621108e-05, b: 0.08567281970489002}
    bucket: {a: 1.172887347472544e-05, b: -0.09595627997047441}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.4}
    boom: {delay_s: 0.2}
    stick: {delay_s: 0.2}
    bucket: {delay_s: 0.2}
- type: lag
  joints:
    swing: {tau_s: 0.1504656501698515}
    boom: {tau_s: 0.15081957516737426}
    stick: {tau_s: 0.15015849992090338}
    bucket: {tau_s: 0.14981826743859797}
- type: dead_zone
  joints:
    swing: {width: 0.2205114568644778}
    boom: {width: 0.15034159403915662}
    stick: {width: 0.18176691045965523}
    bucket: {width: 0.1988446681704636}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6674854361691878}
    boom: {max_speed: 0.4628039651338364}
    stick: {max_speed: 0.6151720084620086}
    bucket: {max_speed: 0.707784004582178}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.3086178127603998, gain_neg: 1.0}
    boom: {gain_pos: 0.669969019850807, gain_neg: 1.0}
    stick: {gain_pos: 1.307044526172593, gain_neg: 1.0}
    bucket: {gain_pos: 1.5571051754218321, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: 0.10450215049532184, k_neg: -0.24601981820232266}
    boom: {k_pos: 0.032647211386572214, k_neg: -0.5564516802874513}
    stick: {k_pos: -0.024504457449159984, k_neg: -0.018334043385385725}
    bucket: {k_pos: 0.0506969832203295, k_neg: -0.45247628062652473}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 203.58097548213223}
    boom: {lpm_per_rad_s: 701.5813615227088}
    stick: {lpm_per_rad_s: 416.24846425159774}
    bucket: {lpm_per_rad_s: 177.34510214493454}
