# Stand-in machine (issue 13): the realistic machine on a winter morning, oil at 15 degC all session (short jobs,
# no warm-up). No demonstration was recorded cold.
# The oil temperature is baked into the gains (the virtual excavator's oil signal stays at its 50 degC default,
# so this file has no oil_temperature effect): realistic.yaml's viscosity law at 15 degC, x0.71 for swing and
# boom (n = 0.3), x0.76 for stick and bucket (n = 0.25), on the Eq. 1 line and on the flow limits; viscous pilot
# oil: spool lag 0.25 s, delays 0.05 s longer. Dead zones, asymmetry, payload and pump as realistic.yaml.
name: cold
description: Stand-in machine, cold oil (a winter morning, 15 degC oil, no warm-up), 24-29 % slower, slower spools,
  0.05 s later.
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_s
  step_s: 0.1
  neutral_hold: true
  joints:                                 # a = speed at full deflection / 8190, b = -8190 a
    swing: {a: -1.04029e-4, b: 0.852}    # x0.71
    boom: {a: 6.06838e-5, b: -0.497}     # x0.71
    stick: {a: -9.74359e-5, b: 0.798}    # x0.76
    bucket: {a: 1.39194e-4, b: -1.14}    # x0.76
effects:
  - type: delay                           # CAN + pilot stage + hose compliance
    joints:
      all: {delay_s: 0.25}
      swing: {delay_s: 0.35}               # swing motor starts later (large inertia)
  - type: lag                             # spool: 3 tau = 0.45 s ~ the 0.5 s neutral-to-full slew
    joints:
      all: {tau_s: 0.25}
  - type: dead_zone                       # spool overlap, fraction of full command
    joints:
      swing: {width: 0.22}
      boom: {width: 0.15}
      stick: {width: 0.18}
      bucket: {width: 0.2}
  - type: saturation                      # valve flow limit (EfficientTrack: flat above ~65 % opening)
    options: {shape: hard}
    joints:
      swing: {max_speed: 0.639}
      boom: {max_speed: 0.355}
      stick: {max_speed: 0.578}
      bucket: {max_speed: 0.836}
  - type: asymmetry                       # rod/piston area ratio; gravity helps boom-down
    joints:
      boom: {gain_pos: 0.9, gain_neg: 1.1}
      stick: {gain_pos: 1.08, gain_neg: 0.92}
      bucket: {gain_pos: 1.09, gain_neg: 0.91}
  - type: payload                         # per m^3 of soil in the bucket (full bucket ~1.2 m^3)
    joints:
      boom: {k_pos: 0.12, k_neg: -0.05}   # lifting 14 % slower with a full bucket, lowering 6 % faster
      bucket: {k_pos: 0.05, k_neg: 0.05}
  - type: flow_sharing                    # one ~430 L/min pump for all functions
    params: {pump_lpm: 430.0}
    joints:                               # flow needed per rad/s (cylinder area x lever arm)
      swing: {lpm_per_rad_s: 200.0}
      boom: {lpm_per_rad_s: 700.0}
      stick: {lpm_per_rad_s: 420.0}
      bucket: {lpm_per_rad_s: 180.0}
  - type: noise                           # measured positions only (encoder for swing, inclinometers)
    options: {seed: 0}
    joints:
      swing: {std: 0.0005}
      boom: {std: 0.001}
      stick: {std: 0.001}
      bucket: {std: 0.001}
