name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.464423677254967e-05, b: 0.11998428181473265}
    boom: {a: 9.363818926829696e-06, b: -0.07673099166223576}
    stick: {a: -1.1812125630691148e-05, b: 0.09672442164378127}
    bucket: {a: 1.666112286905616e-05, b: -0.13647012218467894}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.30000000000000004}
    boom: {delay_s: 0.2}
    stick: {delay_s: 0.2}
    bucket: {delay_s: 0.2}
- type: lag
  joints:
    swing: {tau_s: 0.14997934963709883}
    boom: {tau_s: 0.14999114063238103}
    stick: {tau_s: 0.150561167782261}
    bucket: {tau_s: 0.15001004691614925}
- type: dead_zone
  joints:
    swing: {width: 0.21959032136096446}
    boom: {width: 0.14976042812352444}
    stick: {width: 0.18011151085282512}
    bucket: {width: 0.20005548995739067}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.900822111226791}
    boom: {max_speed: 0.549988238133448}
    stick: {max_speed: 0.6974357863898184}
    bucket: {max_speed: 1.0018926620050008}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9988391376490551, gain_neg: 1.0}
    boom: {gain_pos: 0.8208179002024641, gain_neg: 1.0}
    stick: {gain_pos: 1.1741670559127446, gain_neg: 1.0}
    bucket: {gain_pos: 1.1990397597879203, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0001002195939876793, k_neg: -0.0008661885027047348}
    boom: {k_pos: 0.12217654616921023, k_neg: -0.05279660663774085}
    stick: {k_pos: -6.84662582511218e-05, k_neg: 0.0005785027153686523}
    bucket: {k_pos: 0.051092130338152755, k_neg: 0.05010740442209664}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 201.16898990369992}
    boom: {lpm_per_rad_s: 698.0982069156357}
    stick: {lpm_per_rad_s: 418.9629681640573}
    bucket: {lpm_per_rad_s: 180.98264496446427}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.000491490098582068}
    boom: {std: 0.0009765547244883485}
    stick: {std: 0.0010057082569517246}
    bucket: {std: 0.0009582999334696807}
