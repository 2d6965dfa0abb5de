name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4664157621544259e-05, b: 0.12011802369696188}
    boom: {a: 9.411177840487992e-06, b: -0.07710489798582247}
    stick: {a: -1.1814217740288523e-05, b: 0.0968608921320716}
    bucket: {a: 1.6662393327782885e-05, b: -0.13651585874370922}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.1996637042036803}
    boom: {delay_s: 0.11972109239163953}
    stick: {delay_s: 0.11968983273224704}
    bucket: {delay_s: 0.11955277158380295}
- type: lag
  joints:
    swing: {tau_s: 0.0802072003187051}
    boom: {tau_s: 0.07996070564312069}
    stick: {tau_s: 0.07998663573512266}
    bucket: {tau_s: 0.08020825383402928}
- type: dead_zone
  joints:
    swing: {width: 0.18001203719433606}
    boom: {width: 0.11007337333531936}
    stick: {width: 0.14035451895502546}
    bucket: {width: 0.15977949231743016}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.9725487053072155}
    boom: {max_speed: 0.5942299230090203}
    stick: {max_speed: 0.7578472572594634}
    bucket: {max_speed: 1.082093479181547}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9997154643208719, gain_neg: 1.0}
    boom: {gain_pos: 0.8186620550897475, gain_neg: 1.0}
    stick: {gain_pos: 1.1703958229913594, gain_neg: 1.0}
    bucket: {gain_pos: 1.196329456221776, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: 0.0009690607484241875, k_neg: -0.0005402971238050608}
    boom: {k_pos: 0.11803335470351975, k_neg: -0.04657571180105298}
    stick: {k_pos: 0.0007858387066204061, k_neg: -0.00043886897095136914}
    bucket: {k_pos: 0.04740699679645809, k_neg: 0.05009713877231658}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 171.55176101800555}
    boom: {lpm_per_rad_s: 603.7464427436258}
    stick: {lpm_per_rad_s: 361.11367565071527}
    bucket: {lpm_per_rad_s: 154.84480553485503}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004910007776149366}
    boom: {std: 0.0009766963256709865}
    stick: {std: 0.0010048597220136078}
    bucket: {std: 0.0009562120939311707}
