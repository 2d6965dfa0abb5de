name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0392701352773265e-05, b: 0.08513431482916871}
    boom: {a: 6.681300421446046e-06, b: -0.05477171397139134}
    stick: {a: -8.979818602753728e-06, b: 0.07360100600107183}
    bucket: {a: 1.2669488620436914e-05, b: -0.10378180285396613}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.34989519352243226}
    boom: {delay_s: 0.25060425905076417}
    stick: {delay_s: 0.24963856892197686}
    bucket: {delay_s: 0.2490225815338776}
- type: lag
  joints:
    swing: {tau_s: 0.25033865117688436}
    boom: {tau_s: 0.24867684268855825}
    stick: {tau_s: 0.25010059103911825}
    bucket: {tau_s: 0.2510718166231244}
- type: dead_zone
  joints:
    swing: {width: 0.21915317256933703}
    boom: {width: 0.15119009815237713}
    stick: {width: 0.1806090947820203}
    bucket: {width: 0.19967348460438092}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6396160519111228}
    boom: {max_speed: 0.3901271425018601}
    stick: {max_speed: 0.5326313521861221}
    bucket: {max_speed: 0.7612520461023033}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9991118648776645, gain_neg: 1.0}
    boom: {gain_pos: 0.8198334959620216, gain_neg: 1.0}
    stick: {gain_pos: 1.1716853557348648, gain_neg: 1.0}
    bucket: {gain_pos: 1.1984501996736678, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0003104520605716197, k_neg: 0.0001415330898967516}
    boom: {k_pos: 0.12129799987198574, k_neg: -0.04824401400325215}
    stick: {k_pos: -0.0018446916189905566, k_neg: -0.0010919223634600762}
    bucket: {k_pos: 0.05006196070289945, k_neg: 0.051734593363338265}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 196.6317950923537}
    boom: {lpm_per_rad_s: 705.5954143126678}
    stick: {lpm_per_rad_s: 418.98383438396047}
    bucket: {lpm_per_rad_s: 181.07789414520926}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.00048753514845071194}
    boom: {std: 0.0010253858762228453}
    stick: {std: 0.0010084286783306837}
    bucket: {std: 0.0009894750075836094}
