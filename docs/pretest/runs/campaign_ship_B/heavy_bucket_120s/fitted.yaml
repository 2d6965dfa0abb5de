name: runs/campaign_ship_B/heavy_bucket_120s/round0.yaml+slew@boom,stick,bucket
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4618058552068031e-05, b: 0.11967366832281047}
    boom: {a: 1.0449011200683826e-05, b: -0.08539573852309104}
    stick: {a: -1.0663605306018565e-05, b: 0.08731077875531267}
    bucket: {a: 1.6284295281973286e-05, b: -0.13324865785638096}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.40033130376305537}
    boom: {delay_s: 0.2650719133778516}
    stick: {delay_s: 0.19941114597301568}
    bucket: {delay_s: 0.20160951747486527}
- type: lag
  joints:
    swing: {tau_s: 0.14940964937147225}
    boom: {tau_s: 0.0}
    stick: {tau_s: 0.15049450528344974}
    bucket: {tau_s: 0.14640007943227745}
- type: slew
  joints:
    boom: {max_rate: 5.8584814004047185}
    stick: {max_rate: 1000.0}
    bucket: {max_rate: 1000.0}
- type: dead_zone
  joints:
    swing: {width: 0.21960266234647305}
    boom: {width: 0.15720417879873}
    stick: {width: 0.18057530596626378}
    bucket: {width: 0.19680279003972695}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.7999398897305053}
    boom: {max_speed: 0.6111196299214843}
    stick: {max_speed: 0.6323695350839955}
    bucket: {max_speed: 0.9922636625568274}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.001898955086394, gain_neg: 1.0}
    boom: {gain_pos: 0.5324828970211365, gain_neg: 1.0}
    stick: {gain_pos: 1.298213729944312, gain_neg: 1.0}
    bucket: {gain_pos: 1.0942099004931582, gain_neg: 1.0}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 211.10694800466777}
    boom: {lpm_per_rad_s: 721.416082628256}
    stick: {lpm_per_rad_s: 413.0635083078868}
    bucket: {lpm_per_rad_s: 176.66561134118945}
