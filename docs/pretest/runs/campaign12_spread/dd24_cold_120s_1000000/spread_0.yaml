name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0371555641534298e-05, b: 0.08494724969237202}
    boom: {a: 6.619860332515752e-06, b: -0.05434723069508734}
    stick: {a: -9.001377703066295e-06, b: 0.07374188032488518}
    bucket: {a: 1.2651047736657415e-05, b: -0.10370822209923727}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.3495095463148021}
    boom: {delay_s: 0.24984322583323673}
    stick: {delay_s: 0.24980873278482923}
    bucket: {delay_s: 0.2493138040667996}
- type: lag
  joints:
    swing: {tau_s: 0.2501790850924533}
    boom: {tau_s: 0.24936768904374398}
    stick: {tau_s: 0.25055228749146224}
    bucket: {tau_s: 0.24991263498885277}
- type: dead_zone
  joints:
    swing: {width: 0.21937323872397707}
    boom: {width: 0.1484538536353838}
    stick: {width: 0.18007705073014904}
    bucket: {width: 0.2001462660291288}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6392030490536651}
    boom: {max_speed: 0.3912416336128024}
    stick: {max_speed: 0.5300373433059106}
    bucket: {max_speed: 0.759930662321336}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.002016794043907, gain_neg: 1.0}
    boom: {gain_pos: 0.8235791493038129, gain_neg: 1.0}
    stick: {gain_pos: 1.1684854822960011, gain_neg: 1.0}
    bucket: {gain_pos: 1.2029576523472858, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.001959554068651564, k_neg: -0.010485071001960118}
    boom: {k_pos: 0.12320348132565559, k_neg: -0.049798541386764754}
    stick: {k_pos: -0.007351461650818993, k_neg: 0.005284591396552442}
    bucket: {k_pos: 0.0023288880125972786, k_neg: 0.049382027722572906}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 195.75824505466264}
    boom: {lpm_per_rad_s: 688.7155923679687}
    stick: {lpm_per_rad_s: 423.1496908594027}
    bucket: {lpm_per_rad_s: 190.68503683566735}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0005169416330078251}
    boom: {std: 0.0009542642030054333}
    stick: {std: 0.0010267745087764162}
    bucket: {std: 0.0009283207747314081}
