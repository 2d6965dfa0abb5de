name: cold
description: Stand-in machine, cold oil (a winter morning, 15 degC oil, no warm-up),
  24-29 % slower, slower spools, 0.05 s later.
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
    all:
      delay_s: 0.25
    swing:
      delay_s: 0.35
- type: lag
  joints:
    all:
      tau_s: 0.25
- type: dead_zone
  joints:
    swing:
      width: 0.22
    boom:
      width: 0.14914013168840232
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
    boom:
      k_pos: 0.12
      k_neg: -0.05
    bucket:
      k_pos: 0.05
      k_neg: 0.05
- type: flow_sharing
  params:
    pump_lpm: 430.0
  joints:
    swing:
      lpm_per_rad_s: 200.0
    boom:
      lpm_per_rad_s: 700.0
    stick:
      lpm_per_rad_s: 420.0
    bucket:
      lpm_per_rad_s: 180.0
- type: noise
  options:
    seed: 0
  joints:
    swing:
      std: 0.0005
    boom:
      std: 0.001
    stick:
      std: 0.001
    bucket:
      std: 0.001
