name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4657381359688287e-05, b: 0.12004060946074481}
    boom: {a: 1.077038528542965e-05, b: -0.08819276788479254}
    stick: {a: -1.067055325485683e-05, b: 0.08740290851947938}
    bucket: {a: 1.66680306317815e-05, b: -0.13647577520606893}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.4}
    boom: {delay_s: 0.2}
    stick: {delay_s: 0.2}
    bucket: {delay_s: 0.2}
- type: lag
  joints:
    swing: {tau_s: 0.1500316517765499}
    boom: {tau_s: 0.1503089729207148}
    stick: {tau_s: 0.1500399623040321}
    bucket: {tau_s: 0.1498320652394423}
- type: dead_zone
  joints:
    swing: {width: 0.22017447764811504}
    boom: {width: 0.14933329385537125}
    stick: {width: 0.18080671192754147}
    bucket: {width: 0.199738843906439}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.8000072196486433}
    boom: {max_speed: 0.6294640429301936}
    stick: {max_speed: 0.6317682001292965}
    bucket: {max_speed: 1.0012893447228517}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0002156276068421, gain_neg: 1.0}
    boom: {gain_pos: 0.5700621091027454, gain_neg: 1.0}
    stick: {gain_pos: 1.2993591315630657, gain_neg: 1.0}
    bucket: {gain_pos: 1.0984766459307493, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -4.066065001425964e-05, k_neg: 0.00010855904805734101}
    boom: {k_pos: 0.19902548542125983, k_neg: -0.07987376741484645}
    stick: {k_pos: -0.0009573226541584827, k_neg: 0.0013049201734547278}
    bucket: {k_pos: 0.050483258809971454, k_neg: 0.04996424379539937}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 200.18032463234067}
    boom: {lpm_per_rad_s: 699.8877635984525}
    stick: {lpm_per_rad_s: 419.979260670996}
    bucket: {lpm_per_rad_s: 179.8884326631622}
