name: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.44819353410821e-05, b: 0.11856394373498651}
    boom: {a: 9.148543316961826e-06, b: -0.07536641740312265}
    stick: {a: -1.1467689050900133e-05, b: 0.09399522579781909}
    bucket: {a: 1.609583312588136e-05, b: -0.1318587525530798}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.22850115747135277}
    boom: {delay_s: 0.14266609505895797}
    stick: {delay_s: 0.1429361983126636}
    bucket: {delay_s: 0.14289314371539355}
- type: lag
  joints:
    swing: {tau_s: 0.0}
    boom: {tau_s: 0.0}
    stick: {tau_s: 0.0}
    bucket: {tau_s: 0.0}
- type: dead_zone
  joints:
    swing: {width: 0.18294897218870035}
    boom: {width: 0.1105541872570459}
    stick: {width: 0.13739922190268095}
    bucket: {width: 0.16166779507475862}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.9700072686214982}
    boom: {max_speed: 0.6034145735477785}
    stick: {max_speed: 0.7616463283936851}
    bucket: {max_speed: 1.0682585042533805}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0003133137350995, gain_neg: 1.0}
    boom: {gain_pos: 0.7925408697874339, gain_neg: 1.0}
    stick: {gain_pos: 1.1595979272451113, gain_neg: 1.0}
    bucket: {gain_pos: 1.1866431593228037, gain_neg: 1.0}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 174.8015074224692}
    boom: {lpm_per_rad_s: 604.8179063078558}
    stick: {lpm_per_rad_s: 364.7014142639718}
    bucket: {lpm_per_rad_s: 154.1251879626299}
