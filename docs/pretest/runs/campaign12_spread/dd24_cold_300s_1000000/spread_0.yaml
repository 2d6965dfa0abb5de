name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0393467613182864e-05, b: 0.08512898975182598}
    boom: {a: 6.682327482947451e-06, b: -0.05480096056633522}
    stick: {a: -8.959180814934396e-06, b: 0.07340565532197629}
    bucket: {a: 1.2645614276153066e-05, b: -0.10360982168544271}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.34997168268239476}
    boom: {delay_s: 0.24945071957063567}
    stick: {delay_s: 0.24999209369586567}
    bucket: {delay_s: 0.25047826315191196}
- type: lag
  joints:
    swing: {tau_s: 0.25036067233783116}
    boom: {tau_s: 0.2509034050618484}
    stick: {tau_s: 0.24993716357189805}
    bucket: {tau_s: 0.24987683761704504}
- type: dead_zone
  joints:
    swing: {width: 0.21940734841551673}
    boom: {width: 0.15094337731950552}
    stick: {width: 0.18019215662012514}
    bucket: {width: 0.19978907310626356}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6392236206203818}
    boom: {max_speed: 0.38966159511476905}
    stick: {max_speed: 0.5326843739667158}
    bucket: {max_speed: 0.7609929948042041}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9997066552735501, gain_neg: 1.0}
    boom: {gain_pos: 0.8214853956706373, gain_neg: 1.0}
    stick: {gain_pos: 1.1732631298377787, gain_neg: 1.0}
    bucket: {gain_pos: 1.1999196665089942, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0006192617324219357, k_neg: 0.00041417722389551915}
    boom: {k_pos: 0.12109147803819581, k_neg: -0.045221061368553084}
    stick: {k_pos: 0.0008073539687449659, k_neg: -0.0018297767995370787}
    bucket: {k_pos: 0.05120372758579819, k_neg: 0.050183744458038027}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 197.8021423786856}
    boom: {lpm_per_rad_s: 702.1639404498192}
    stick: {lpm_per_rad_s: 420.26148234701037}
    bucket: {lpm_per_rad_s: 179.84833083291733}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004841062639445562}
    boom: {std: 0.0010090978777037316}
    stick: {std: 0.0009880013162626424}
    bucket: {std: 0.0010277291402480953}
