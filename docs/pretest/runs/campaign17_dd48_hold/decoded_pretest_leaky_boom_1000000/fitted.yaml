name: runs/c17/dd_pretest_1000000/round0.yaml+leak@boom,stick+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4637857705332106e-05, b: 0.11990406101277672}
    boom: {a: 9.310995226181686e-06, b: -0.07631513171074057}
    stick: {a: -1.1808168353891535e-05, b: 0.09677489043831136}
    bucket: {a: 1.666334769015058e-05, b: -0.13650328931947692}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.2998286855140363}
    boom: {delay_s: 0.19857444332814417}
    stick: {delay_s: 0.19962912997820578}
    bucket: {delay_s: 0.19999998693110618}
- type: lag
  joints:
    swing: {tau_s: 0.14994150717384858}
    boom: {tau_s: 0.15234532872491652}
    stick: {tau_s: 0.15036262609218268}
    bucket: {tau_s: 0.14979287298021188}
- type: dead_zone
  joints:
    swing: {width: 0.21983303624102657}
    boom: {width: 0.148752997403731}
    stick: {width: 0.18036241756337618}
    bucket: {width: 0.19989568526738546}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.901087261966398}
    boom: {max_speed: 0.5461347821539793}
    stick: {max_speed: 0.6978964878623526}
    bucket: {max_speed: 1.0003930816123594}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9997756021162063, gain_neg: 1.0}
    boom: {gain_pos: 0.8263847017335446, gain_neg: 1.0}
    stick: {gain_pos: 1.1718245340514142, gain_neg: 1.0}
    bucket: {gain_pos: 1.1969117124522584, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.00042693271483889146, k_neg: -0.000475156060937461}
    boom: {k_pos: 0.12115172166434982, k_neg: -0.05896508067508125}
    stick: {k_pos: -0.0011249296946890012, k_neg: -0.0021054172288816073}
    bucket: {k_pos: 0.04888190321655439, k_neg: 0.04954287047766746}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 200.3565208844182}
    boom: {lpm_per_rad_s: 699.2243581511372}
    stick: {lpm_per_rad_s: 419.1148008350518}
    bucket: {lpm_per_rad_s: 180.7528447610629}
- type: leak
  joints:
    boom: {drift: -0.003952114908663475}
    stick: {drift: -0.0032000655632897367}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004911671052070633}
    boom: {std: 0.0009741664484495573}
    stick: {std: 0.001004711231286129}
    bucket: {std: 0.000957814744000377}
