name: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4635354965520166e-05, b: 0.11984936399960491}
    boom: {a: 1.0450347368205645e-05, b: -0.08480896189160528}
    stick: {a: -1.0664327074323837e-05, b: 0.08736976101639994}
    bucket: {a: 1.6277430749528555e-05, b: -0.13327854928064917}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.40075680704569466}
    boom: {delay_s: 0.25308557701072365}
    stick: {delay_s: 0.1990220351519052}
    bucket: {delay_s: 0.20000740944462328}
- type: lag
  joints:
    swing: {tau_s: 0.1493564075836633}
    boom: {tau_s: 0.0}
    stick: {tau_s: 0.15031996005359113}
    bucket: {tau_s: 0.14976986035431383}
- type: dead_zone
  joints:
    swing: {width: 0.21995217513469478}
    boom: {width: 0.15113279686431785}
    stick: {width: 0.18074717350291536}
    bucket: {width: 0.19819789356950848}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.7995399231533739}
    boom: {max_speed: 0.6005926347297166}
    stick: {max_speed: 0.6312398628275325}
    bucket: {max_speed: 0.9783828687414707}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0018928375983065, gain_neg: 1.0}
    boom: {gain_pos: 0.513417145079779, gain_neg: 1.0}
    stick: {gain_pos: 1.3011000563938329, gain_neg: 1.0}
    bucket: {gain_pos: 1.0991372470288507, gain_neg: 1.0}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 202.72074403903844}
    boom: {lpm_per_rad_s: 716.2528926163632}
    stick: {lpm_per_rad_s: 416.17022335972166}
    bucket: {lpm_per_rad_s: 179.50399039802124}
