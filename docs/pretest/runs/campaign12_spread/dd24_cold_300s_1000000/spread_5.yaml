name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.038482756522894e-05, b: 0.08508492748469128}
    boom: {a: 6.668389058966953e-06, b: -0.054664218407117555}
    stick: {a: -8.949098668889757e-06, b: 0.07333030062644103}
    bucket: {a: 1.2660582759489523e-05, b: -0.10369953408498579}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.3503028755801673}
    boom: {delay_s: 0.25140639409634097}
    stick: {delay_s: 0.250073943257029}
    bucket: {delay_s: 0.250225291594353}
- type: lag
  joints:
    swing: {tau_s: 0.24966004763146218}
    boom: {tau_s: 0.24726033875412573}
    stick: {tau_s: 0.24997865104881767}
    bucket: {tau_s: 0.24977423042152105}
- type: dead_zone
  joints:
    swing: {width: 0.21958796672290828}
    boom: {width: 0.15085334286302335}
    stick: {width: 0.1795470592889816}
    bucket: {width: 0.2001702905389992}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6405596381424105}
    boom: {max_speed: 0.38990505825620697}
    stick: {max_speed: 0.5327936894466097}
    bucket: {max_speed: 0.7612713161824981}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9992298670187785, gain_neg: 1.0}
    boom: {gain_pos: 0.8209586854022457, gain_neg: 1.0}
    stick: {gain_pos: 1.1737021100538803, gain_neg: 1.0}
    bucket: {gain_pos: 1.19847008142964, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0018788629495626787, k_neg: -0.003070458055628944}
    boom: {k_pos: 0.12190513246982031, k_neg: -0.05022024291593656}
    stick: {k_pos: 0.0002377749200632059, k_neg: -0.0028172639752785614}
    bucket: {k_pos: 0.0494689485885216, k_neg: 0.04909930692914517}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 200.25804812207826}
    boom: {lpm_per_rad_s: 698.6436813410675}
    stick: {lpm_per_rad_s: 420.90211880508474}
    bucket: {lpm_per_rad_s: 181.15676586715696}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004966663839296842}
    boom: {std: 0.0010577541889186329}
    stick: {std: 0.0010197096378206164}
    bucket: {std: 0.0010156419764629928}
