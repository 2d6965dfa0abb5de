name: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4626346697626796e-05, b: 0.11979646460843335}
    boom: {a: 9.479258099283411e-06, b: -0.07763540108801857}
    stick: {a: -1.1750694170701458e-05, b: 0.09608515806834175}
    bucket: {a: 1.6560395266201575e-05, b: -0.1355723181773521}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.4}
    boom: {delay_s: 0.30000000000000004}
    stick: {delay_s: 0.30000000000000004}
    bucket: {delay_s: 0.30000000000000004}
- type: lag
  joints:
    swing: {tau_s: 0.2002085789901486}
    boom: {tau_s: 0.20101686484084424}
    stick: {tau_s: 0.1999162513748849}
    bucket: {tau_s: 0.19989378461280297}
- type: dead_zone
  joints:
    swing: {width: 0.2696253949448855}
    boom: {width: 0.2004507768195245}
    stick: {width: 0.23014745275219714}
    bucket: {width: 0.24979527913169125}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.7647611533153339}
    boom: {max_speed: 0.4691789058236804}
    stick: {max_speed: 0.5883528125676023}
    bucket: {max_speed: 0.8464991891650955}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0014492635695036, gain_neg: 1.0}
    boom: {gain_pos: 0.8065898022371825, gain_neg: 1.0}
    stick: {gain_pos: 1.1905375209443463, gain_neg: 1.0}
    bucket: {gain_pos: 1.196498397967418, gain_neg: 1.0}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 250.04421145654842}
    boom: {lpm_per_rad_s: 875.6890048951803}
    stick: {lpm_per_rad_s: 524.1680192198027}
    bucket: {lpm_per_rad_s: 224.132748943037}
