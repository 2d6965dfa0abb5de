name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4645053844604605e-05, b: 0.11997775464015394}
    boom: {a: 9.408591213124706e-06, b: -0.07707759248203393}
    stick: {a: -1.1769346234042588e-05, b: 0.09627566815836885}
    bucket: {a: 1.6664729492809084e-05, b: -0.13644899218878834}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.4}
    boom: {delay_s: 0.30000000000000004}
    stick: {delay_s: 0.30000000000000004}
    bucket: {delay_s: 0.30000000000000004}
- type: lag
  joints:
    swing: {tau_s: 0.2001994144438844}
    boom: {tau_s: 0.20113486131202762}
    stick: {tau_s: 0.20014545566072267}
    bucket: {tau_s: 0.19992546458641955}
- type: dead_zone
  joints:
    swing: {width: 0.2696518525954595}
    boom: {width: 0.199723516340619}
    stick: {width: 0.23012664826526014}
    bucket: {width: 0.2496866583811769}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.7653211322796141}
    boom: {max_speed: 0.4665659075750882}
    stick: {max_speed: 0.5877501092796642}
    bucket: {max_speed: 0.8508536469352797}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9989303797413812, gain_neg: 1.0}
    boom: {gain_pos: 0.8194197968777865, gain_neg: 1.0}
    stick: {gain_pos: 1.1853619082915907, gain_neg: 1.0}
    bucket: {gain_pos: 1.1979296294364938, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0007389832622662588, k_neg: 0.0032913690269685586}
    boom: {k_pos: 0.11905499060227225, k_neg: -0.05562010429767773}
    stick: {k_pos: 0.0008194623092327762, k_neg: -0.0030918281861670076}
    bucket: {k_pos: 0.05202394061477599, k_neg: 0.050618008616054005}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 248.8969917333399}
    boom: {lpm_per_rad_s: 876.381881723697}
    stick: {lpm_per_rad_s: 524.9757471914972}
    bucket: {lpm_per_rad_s: 225.55813164547595}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004922255946146323}
    boom: {std: 0.0009743616754398402}
    stick: {std: 0.0010050878461573558}
    bucket: {std: 0.0009572711511655401}
