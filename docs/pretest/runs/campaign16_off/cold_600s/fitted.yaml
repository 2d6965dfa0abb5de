name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0398463753285454e-05, b: 0.08516073262196083}
    boom: {a: 6.68383703506027e-06, b: -0.05475327351134361}
    stick: {a: -8.959870559153401e-06, b: 0.0734085022117324}
    bucket: {a: 1.2671995271735925e-05, b: -0.10378152028692343}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.34988630708070717}
    boom: {delay_s: 0.24962741015966042}
    stick: {delay_s: 0.2501914256546504}
    bucket: {delay_s: 0.24998501940630197}
- type: lag
  joints:
    swing: {tau_s: 0.25024113077732685}
    boom: {tau_s: 0.2503591972168302}
    stick: {tau_s: 0.24932482674230516}
    bucket: {tau_s: 0.250198432802407}
- type: dead_zone
  joints:
    swing: {width: 0.21977369382118747}
    boom: {width: 0.15047064969628382}
    stick: {width: 0.1799389036440612}
    bucket: {width: 0.20006912815121522}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6390707371756794}
    boom: {max_speed: 0.3902952159541986}
    stick: {max_speed: 0.5325693089971627}
    bucket: {max_speed: 0.7611814393071133}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0002169477631384, gain_neg: 1.0}
    boom: {gain_pos: 0.8187214105019054, gain_neg: 1.0}
    stick: {gain_pos: 1.1723498561811723, gain_neg: 1.0}
    bucket: {gain_pos: 1.197851688798133, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0005670050366113887, k_neg: -0.00011529008141622205}
    boom: {k_pos: 0.12026352122255284, k_neg: -0.048928944286419765}
    stick: {k_pos: -0.0011842636024281992, k_neg: -0.0012711538563803262}
    bucket: {k_pos: 0.04999270381612973, k_neg: 0.0503367989317278}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 198.64333987527124}
    boom: {lpm_per_rad_s: 700.8585313433233}
    stick: {lpm_per_rad_s: 420.9512874297596}
    bucket: {lpm_per_rad_s: 180.51000294005203}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.00047781179003602084}
    boom: {std: 0.0010103944936695757}
    stick: {std: 0.0009775874744121405}
    bucket: {std: 0.001021786287880485}
