name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0398979986517277e-05, b: 0.08517307757289022}
    boom: {a: 6.701359892724811e-06, b: -0.054907610265567945}
    stick: {a: -8.946464072213878e-06, b: 0.07330077745795403}
    bucket: {a: 1.266809775335336e-05, b: -0.10377918424588348}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.35023016233279125}
    boom: {delay_s: 0.24957089041546499}
    stick: {delay_s: 0.250216267880543}
    bucket: {delay_s: 0.249631472054508}
- type: lag
  joints:
    swing: {tau_s: 0.24979969921323306}
    boom: {tau_s: 0.25079064351421726}
    stick: {tau_s: 0.24931402215725096}
    bucket: {tau_s: 0.2506309142788246}
- type: dead_zone
  joints:
    swing: {width: 0.21969897000943256}
    boom: {width: 0.15125955173495823}
    stick: {width: 0.17993844915930574}
    bucket: {width: 0.20018812063021418}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6391072435388805}
    boom: {max_speed: 0.39045284719191686}
    stick: {max_speed: 0.5330647090290437}
    bucket: {max_speed: 0.7611049355210057}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9995333853249689, gain_neg: 1.0}
    boom: {gain_pos: 0.8183686863731467, gain_neg: 1.0}
    stick: {gain_pos: 1.1742021001905245, gain_neg: 1.0}
    bucket: {gain_pos: 1.1986175294294552, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: 0.0003471912106296593, k_neg: 0.00039934658615384895}
    boom: {k_pos: 0.12131451598387534, k_neg: -0.0471226904308011}
    stick: {k_pos: 0.0015842653650404441, k_neg: -0.0012969459095272338}
    bucket: {k_pos: 0.0498865310313922, k_neg: 0.05059902439588679}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 197.48632239044724}
    boom: {lpm_per_rad_s: 703.0183489161847}
    stick: {lpm_per_rad_s: 420.54880104623277}
    bucket: {lpm_per_rad_s: 179.39204899563225}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.000461162822432193}
    boom: {std: 0.0009925775134319156}
    stick: {std: 0.0009679369002063163}
    bucket: {std: 0.0010746077872603034}
