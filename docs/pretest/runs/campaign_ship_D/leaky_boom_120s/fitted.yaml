name: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4663891875872995e-05, b: 0.12013268036928529}
    boom: {a: 1.0012237032886891e-05, b: -0.08190937073576063}
    stick: {a: -1.174981364935149e-05, b: 0.09592285920628899}
    bucket: {a: 1.6153447987772214e-05, b: -0.13238731469639817}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.30000000000000004}
    boom: {delay_s: 0.2}
    stick: {delay_s: 0.2}
    bucket: {delay_s: 0.2}
- type: lag
  joints:
    swing: {tau_s: 0.14993316355886718}
    boom: {tau_s: 0.14917760600242455}
    stick: {tau_s: 0.14963978585866605}
    bucket: {tau_s: 0.14969134087046362}
- type: dead_zone
  joints:
    swing: {width: 0.21992358780385773}
    boom: {width: 0.15342414794361423}
    stick: {width: 0.1796199621213615}
    bucket: {width: 0.19926941425836384}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.9022525878150711}
    boom: {max_speed: 0.578100274343616}
    stick: {max_speed: 0.6994738234358076}
    bucket: {max_speed: 0.9649053814048653}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9982095917549508, gain_neg: 1.0}
    boom: {gain_pos: 0.7061008822981453, gain_neg: 1.0}
    stick: {gain_pos: 1.1814657001954771, gain_neg: 1.0}
    bucket: {gain_pos: 1.207963566717704, gain_neg: 1.0}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 197.36950770818493}
    boom: {lpm_per_rad_s: 698.6047290920562}
    stick: {lpm_per_rad_s: 422.39218543659297}
    bucket: {lpm_per_rad_s: 180.5878562344826}
