name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0393828750109285e-05, b: 0.08512483953504872}
    boom: {a: 6.686948031760823e-06, b: -0.05478740717665257}
    stick: {a: -8.94926425630609e-06, b: 0.0733013768701502}
    bucket: {a: 1.268376292473788e-05, b: -0.10389833428039506}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.3496406472654587}
    boom: {delay_s: 0.2496211049004146}
    stick: {delay_s: 0.2508327985119181}
    bucket: {delay_s: 0.2482410853629659}
- type: lag
  joints:
    swing: {tau_s: 0.25043932186957285}
    boom: {tau_s: 0.25035792866086426}
    stick: {tau_s: 0.24836925249651828}
    bucket: {tau_s: 0.2516353320119788}
- type: dead_zone
  joints:
    swing: {width: 0.21956008802385188}
    boom: {width: 0.15116529786053023}
    stick: {width: 0.18085107404660852}
    bucket: {width: 0.20004802963092014}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6395763764389648}
    boom: {max_speed: 0.3903441436299475}
    stick: {max_speed: 0.5322040349301255}
    bucket: {max_speed: 0.7608395905079697}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.999567090059595, gain_neg: 1.0}
    boom: {gain_pos: 0.8194684159089398, gain_neg: 1.0}
    stick: {gain_pos: 1.174269492542522, gain_neg: 1.0}
    bucket: {gain_pos: 1.1984372857316397, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.001958742680783082, k_neg: -0.0004620894891032086}
    boom: {k_pos: 0.12030561961852869, k_neg: -0.04854524810792505}
    stick: {k_pos: -0.0005930133118549956, k_neg: -0.002056327198106487}
    bucket: {k_pos: 0.04961918167180704, k_neg: 0.0498152850620018}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 200.3674198993538}
    boom: {lpm_per_rad_s: 700.5134423553525}
    stick: {lpm_per_rad_s: 420.66349795735226}
    bucket: {lpm_per_rad_s: 179.5867477807265}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004659562462473621}
    boom: {std: 0.0010215717138196438}
    stick: {std: 0.0008887296101993622}
    bucket: {std: 0.000993384984097195}
