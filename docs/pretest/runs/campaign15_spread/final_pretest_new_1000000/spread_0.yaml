name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.408684199470429e-05, b: 0.11560361641074507}
    boom: {a: 9.46615687294762e-06, b: -0.07739281471588798}
    stick: {a: -1.1794509362395618e-05, b: 0.09666274376595468}
    bucket: {a: 1.6636718538728786e-05, b: -0.1363668507386676}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.19966240703271182}
    boom: {delay_s: 0.12107172026188813}
    stick: {delay_s: 0.11880672952587079}
    bucket: {delay_s: 0.11888578583072362}
- type: lag
  joints:
    swing: {tau_s: 0.0778898878035851}
    boom: {tau_s: 0.077509923661405}
    stick: {tau_s: 0.08139408330744732}
    bucket: {tau_s: 0.08106003868384874}
- type: dead_zone
  joints:
    swing: {width: 0.17088275442858517}
    boom: {width: 0.11086969642990299}
    stick: {width: 0.14065681791285975}
    bucket: {width: 0.15945173756448316}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 2.8224905173532893}
    boom: {max_speed: 0.5982943050248567}
    stick: {max_speed: 0.7482342232759946}
    bucket: {max_speed: 1.0766642374768511}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9907842571447089, gain_neg: 1.0}
    boom: {gain_pos: 0.8105329346596315, gain_neg: 1.0}
    stick: {gain_pos: 1.1811636042864302, gain_neg: 1.0}
    bucket: {gain_pos: 1.1995675799923073, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.00903216016126909, k_neg: 0.02864151228932375}
    boom: {k_pos: 0.13412057195456484, k_neg: -0.04988455264979424}
    stick: {k_pos: 0.009987788322741744, k_neg: 0.004810839317295824}
    bucket: {k_pos: 0.0481547024016554, k_neg: 0.08564076737612832}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 174.75956208467724}
    boom: {lpm_per_rad_s: 602.8676100025376}
    stick: {lpm_per_rad_s: 360.16595268739877}
    bucket: {lpm_per_rad_s: 153.2610510461838}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 3.831771785192277e-05}
    boom: {std: 0.0009546958598163465}
    stick: {std: 0.0010250294274286762}
    bucket: {std: 0.0009227514345236923}
