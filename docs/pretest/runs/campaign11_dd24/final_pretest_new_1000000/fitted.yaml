name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4664157621386043e-05, b: 0.12011802369414822}
    boom: {a: 9.411177840152554e-06, b: -0.07710489798754906}
    stick: {a: -1.1814217701913424e-05, b: 0.0968608917895085}
    bucket: {a: 1.666239332997287e-05, b: -0.1365158587607326}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.1996637042008433}
    boom: {delay_s: 0.1197210923709287}
    stick: {delay_s: 0.11968983256392492}
    bucket: {delay_s: 0.11955277158232748}
- type: lag
  joints:
    swing: {tau_s: 0.08020720031718204}
    boom: {tau_s: 0.07996070568191871}
    stick: {tau_s: 0.07998663606377264}
    bucket: {tau_s: 0.08020825383259807}
- type: dead_zone
  joints:
    swing: {width: 0.1800120371942632}
    boom: {width: 0.11007337329357104}
    stick: {width: 0.14035451872987517}
    bucket: {width: 0.15977949230709607}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.9725487053538815}
    boom: {max_speed: 0.5942299228527165}
    stick: {max_speed: 0.7578472545119005}
    bucket: {max_speed: 1.0820934793436383}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9997154643802412, gain_neg: 1.0}
    boom: {gain_pos: 0.8186620550976533, gain_neg: 1.0}
    stick: {gain_pos: 1.1703958306138875, gain_neg: 1.0}
    bucket: {gain_pos: 1.1963294559310829, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: 0.0009690610712220426, k_neg: -0.0005402964923435892}
    boom: {k_pos: 0.11803335504334142, k_neg: -0.046575711750938185}
    stick: {k_pos: 0.0007858458766186731, k_neg: -0.0004388763484809962}
    bucket: {k_pos: 0.04740699693715216, k_neg: 0.05009713917013093}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 171.55176094660965}
    boom: {lpm_per_rad_s: 603.746442691957}
    stick: {lpm_per_rad_s: 361.113675709151}
    bucket: {lpm_per_rad_s: 154.84480560757973}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004910007777912081}
    boom: {std: 0.0009766963257024275}
    stick: {std: 0.0010048597209378}
    bucket: {std: 0.0009562120938815002}
