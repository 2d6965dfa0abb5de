name: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.3516800400998363e-05, b: 0.11152412861597145}
    boom: {a: 9.964618561651613e-06, b: -0.08043220167880308}
    stick: {a: -1.0695431548616774e-05, b: 0.08769344553245159}
    bucket: {a: 1.6531222657596155e-05, b: -0.13597397145418116}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.4519720984567091}
    boom: {delay_s: 0.25699160306240026}
    stick: {delay_s: 0.19943821658271513}
    bucket: {delay_s: 0.20165500833178382}
- type: lag
  joints:
    swing: {tau_s: 0.0}
    boom: {tau_s: 0.0}
    stick: {tau_s: 0.1502458897295198}
    bucket: {tau_s: 0.1474535233748491}
- type: dead_zone
  joints:
    swing: {width: 0.22183368680131885}
    boom: {width: 0.16785781171454223}
    stick: {width: 0.18015447641196117}
    bucket: {width: 0.2024735006812741}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 1.8192068934748793}
    boom: {max_speed: 0.5895105823847111}
    stick: {max_speed: 0.6067372484392549}
    bucket: {max_speed: 0.9783877330593287}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9804108654695545, gain_neg: 1.0}
    boom: {gain_pos: 0.571984887564413, gain_neg: 1.0}
    stick: {gain_pos: 1.2944915615097816, gain_neg: 1.0}
    bucket: {gain_pos: 1.1222115406557636, gain_neg: 1.0}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 220.50734802519383}
    boom: {lpm_per_rad_s: 723.7277479427305}
    stick: {lpm_per_rad_s: 413.8732929951748}
    bucket: {lpm_per_rad_s: 172.07891119878033}
