name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4637051168437569e-05, b: 0.11989179524772478}
    boom: {a: 9.405470003848047e-06, b: -0.07733569484415088}
    stick: {a: -1.1829211144220187e-05, b: 0.09668217779281382}
    bucket: {a: 1.6671448065566356e-05, b: -0.1365556700552218}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.30000000000000004}
    boom: {delay_s: 0.2}
    stick: {delay_s: 0.2}
    bucket: {delay_s: 0.2}
- type: lag
  joints:
    swing: {tau_s: 0.14978825137701088}
    boom: {tau_s: 0.15094812330531374}
    stick: {tau_s: 0.1501601890750422}
    bucket: {tau_s: 0.14985119192075996}
- type: dead_zone
  joints:
    swing: {width: 0.2198438756327841}
    boom: {width: 0.15078198125868555}
    stick: {width: 0.1803458802691382}
    bucket: {width: 0.199932724651743}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.9010813646494068}
    boom: {max_speed: 0.5502845532820022}
    stick: {max_speed: 0.7003300892438679}
    bucket: {max_speed: 1.000760973426173}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9996758133184465, gain_neg: 1.0}
    boom: {gain_pos: 0.8137535217247122, gain_neg: 1.0}
    stick: {gain_pos: 1.1690178549036614, gain_neg: 1.0}
    bucket: {gain_pos: 1.1963216079718242, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0005772545303204448, k_neg: 1.4776599295079122e-05}
    boom: {k_pos: 0.11934553526605245, k_neg: -0.05399094112220938}
    stick: {k_pos: 0.0005544580006361436, k_neg: -0.0016010836275660082}
    bucket: {k_pos: 0.0489636851705931, k_neg: 0.04959832259489463}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 199.5151487851181}
    boom: {lpm_per_rad_s: 698.8242206329859}
    stick: {lpm_per_rad_s: 420.40984401086854}
    bucket: {lpm_per_rad_s: 181.80166905049686}
