name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4637050998124657e-05, b: 0.11989179387134447}
    boom: {a: 9.405470006064639e-06, b: -0.077335694861097}
    stick: {a: -1.1829211134978556e-05, b: 0.09668217771571579}
    bucket: {a: 1.6671448062248423e-05, b: -0.13655567002276234}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.30000000000000004}
    boom: {delay_s: 0.2}
    stick: {delay_s: 0.2}
    bucket: {delay_s: 0.2}
- type: lag
  joints:
    swing: {tau_s: 0.14978825131402562}
    boom: {tau_s: 0.1509481232346604}
    stick: {tau_s: 0.15016018904374678}
    bucket: {tau_s: 0.14985119192739094}
- type: dead_zone
  joints:
    swing: {width: 0.21984387595367524}
    boom: {width: 0.15078198143485877}
    stick: {width: 0.18034588027962356}
    bucket: {width: 0.19993272458310854}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.9010813504407839}
    boom: {max_speed: 0.5502845529468936}
    stick: {max_speed: 0.700330088832601}
    bucket: {max_speed: 1.0007609734848177}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9996758242921826, gain_neg: 1.0}
    boom: {gain_pos: 0.8137535208559242, gain_neg: 1.0}
    stick: {gain_pos: 1.1690178529140371, gain_neg: 1.0}
    bucket: {gain_pos: 1.1963216064913478, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.000577256479962901, k_neg: 1.4753062714792478e-05}
    boom: {k_pos: 0.11934553146242781, k_neg: -0.053990943871332076}
    stick: {k_pos: 0.0005544530723174235, k_neg: -0.0016010854262486593}
    bucket: {k_pos: 0.0489636829941348, k_neg: 0.04959832147016866}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 199.5151489271054}
    boom: {lpm_per_rad_s: 698.8242215886389}
    stick: {lpm_per_rad_s: 420.4098433819242}
    bucket: {lpm_per_rad_s: 181.8016689482731}
