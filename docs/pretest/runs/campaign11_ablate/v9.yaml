name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_s
  step_s: 0.1
  neutral_hold: true
  joints:
    swing:
      a: -0.000104029
      b: 0.852
    boom:
      a: 6.06838e-05
      b: -0.497
    stick:
      a: -9.74359e-05
      b: 0.798
    bucket:
      a: 0.000139194
      b: -1.14
effects:
- type: delay
  joints:
    swing:
      delay_s: 0.34964845488170565
    boom:
      delay_s: 0.2509003353031489
    stick:
      delay_s: 0.2502750807786003
    bucket:
      delay_s: 0.24857133797241412
- type: lag
  joints:
    swing:
      tau_s: 0.25001727857957423
    boom:
      tau_s: 0.24729330295608887
    stick:
      tau_s: 0.24920464155318978
    bucket:
      tau_s: 0.25091254370094623
- type: dead_zone
  joints:
    swing:
      width: 0.22
    boom:
      width: 0.15
    stick:
      width: 0.18
    bucket:
      width: 0.2
- type: saturation
  options:
    shape: hard
  joints:
    swing:
      max_speed: 0.639
    boom:
      max_speed: 0.355
    stick:
      max_speed: 0.578
    bucket:
      max_speed: 0.836
- type: asymmetry
  joints:
    boom:
      gain_pos: 0.9
      gain_neg: 1.1
    stick:
      gain_pos: 1.08
      gain_neg: 0.92
    bucket:
      gain_pos: 1.09
      gain_neg: 0.91
- type: payload
  joints:
    swing:
      k_pos: -0.0007538869120138828
      k_neg: -0.0028786436202305216
    boom:
      k_pos: 0.12105658578337772
      k_neg: -0.04879647635087371
    stick:
      k_pos: -0.005629210135463583
      k_neg: 0.0042411078903904316
    bucket:
      k_pos: 0.051746130665332464
      k_neg: 0.051204399734001954
- type: flow_sharing
  params:
    pump_lpm: 430.0
  joints:
    swing:
      lpm_per_rad_s: 199.37008570532169
    boom:
      lpm_per_rad_s: 699.800563476678
    stick:
      lpm_per_rad_s: 419.2916397880809
    bucket:
      lpm_per_rad_s: 182.41760060446114
- type: noise
  options:
    seed: 0
  joints:
    swing:
      std: 0.0004901195155889948
    boom:
      std: 0.0009750344030373395
    stick:
      std: 0.0010049673682912235
    bucket:
      std: 0.0009514237702825956
