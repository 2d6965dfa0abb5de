name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.457398117041536e-05, b: 0.11935143824888701}
    boom: {a: 1.0692152756635012e-05, b: -0.08762847768603518}
    stick: {a: -1.0659277304405535e-05, b: 0.0871960145721441}
    bucket: {a: 1.6648120663270344e-05, b: -0.13651729215372146}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.4}
    boom: {delay_s: 0.2}
    stick: {delay_s: 0.2}
    bucket: {delay_s: 0.2}
- type: lag
  joints:
    swing: {tau_s: 0.1491939463218106}
    boom: {tau_s: 0.14819525824137822}
    stick: {tau_s: 0.15045704084894992}
    bucket: {tau_s: 0.15017070999475868}
- type: dead_zone
  joints:
    swing: {width: 0.22030570778334393}
    boom: {width: 0.14946718968194542}
    stick: {width: 0.18091160726911554}
    bucket: {width: 0.20096453209870271}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 1.8192068934748793}
    boom: {max_speed: 0.5984971005554941}
    stick: {max_speed: 0.6277391242208133}
    bucket: {max_speed: 0.9929706148260901}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0082654241841842, gain_neg: 1.0}
    boom: {gain_pos: 0.5746807623639294, gain_neg: 1.0}
    stick: {gain_pos: 1.3098930323482845, gain_neg: 1.0}
    bucket: {gain_pos: 1.1071939702042481, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: 0.0, k_neg: 0.0}
    boom: {k_pos: 0.0, k_neg: 0.0}
    stick: {k_pos: 0.0, k_neg: 0.0}
    bucket: {k_pos: 0.0, k_neg: 0.0}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 201.25473900336263}
    boom: {lpm_per_rad_s: 696.7748649329455}
    stick: {lpm_per_rad_s: 419.8246865079149}
    bucket: {lpm_per_rad_s: 180.57619848046548}
