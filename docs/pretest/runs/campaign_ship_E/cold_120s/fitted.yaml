name: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0373912410216654e-05, b: 0.08494045972328804}
    boom: {a: 6.806209293721314e-06, b: -0.05555138590877936}
    stick: {a: -8.933406530953477e-06, b: 0.07311319504099412}
    bucket: {a: 1.2285734456765086e-05, b: -0.1006108089707429}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.34965163978359115}
    boom: {delay_s: 0.2510698801458343}
    stick: {delay_s: 0.2504330086135204}
    bucket: {delay_s: 0.24910156967622063}
- type: lag
  joints:
    swing: {tau_s: 0.25002065927769884}
    boom: {tau_s: 0.24699564743193847}
    stick: {tau_s: 0.2491743468914607}
    bucket: {tau_s: 0.24988897399126409}
- type: dead_zone
  joints:
    swing: {width: 0.21973259035768355}
    boom: {width: 0.14891967986990465}
    stick: {width: 0.1801731707850719}
    bucket: {width: 0.19712963922379234}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6405954662703248}
    boom: {max_speed: 0.3959809524119899}
    stick: {max_speed: 0.5317763616783804}
    bucket: {max_speed: 0.7529667414611091}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0031728194412872, gain_neg: 1.0}
    boom: {gain_pos: 0.7559089300017793, gain_neg: 1.0}
    stick: {gain_pos: 1.1812597489020173, gain_neg: 1.0}
    bucket: {gain_pos: 1.1989577039201975, gain_neg: 1.0}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 205.8456207099915}
    boom: {lpm_per_rad_s: 683.7004035812809}
    stick: {lpm_per_rad_s: 422.86586808219255}
    bucket: {lpm_per_rad_s: 178.57670780451497}
