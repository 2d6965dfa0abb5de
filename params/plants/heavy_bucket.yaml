# Stand-in machine (issue 13): the realistic machine fitted with a heavy-duty rock bucket and a hydraulic quick
# coupler (+1.4 t at the end of the stick). No demonstration was recorded with it.
# Against realistic.yaml: the boom lifts 20 % slower and lowers 12 % faster (asymmetry 0.72 / 1.26; the pump
# limits the lowering), the stick moves 10 % slower in its negative direction (gain_neg: out, against the
# weight), the bucket curls 8 % slower, the loaded bucket slows the boom more (payload k_pos 0.2), and the larger
# inertia starts the swing later (delay 0.4 s) and limits it to 0.8 rad/s.
name: heavy_bucket
description: Stand-in machine with a heavy rock bucket and quick coupler (+1.4 t at the stick end), boom up 20 %
  slower, down 12 % faster, slower swing start.
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_s
  step_s: 0.1
  neutral_hold: true
  joints:                                 # a = speed at full deflection / 8190, b = -8190 a
    swing: {a: -1.46520e-4, b: 1.2}       # 1.20 rad/s line at full command
    boom: {a: 8.54701e-5, b: -0.7}        # 0.70
    stick: {a: -1.28205e-4, b: 1.05}      # 1.05
    bucket: {a: 1.83150e-4, b: -1.5}      # 1.50
effects:
  - type: delay                           # CAN + pilot stage + hose compliance
    joints:
      all: {delay_s: 0.2}
      swing: {delay_s: 0.4}               # swing motor starts later (large inertia)
  - type: lag                             # spool: 3 tau = 0.45 s ~ the 0.5 s neutral-to-full slew
    joints:
      all: {tau_s: 0.15}
  - type: dead_zone                       # spool overlap, fraction of full command
    joints:
      swing: {width: 0.22}
      boom: {width: 0.15}
      stick: {width: 0.18}
      bucket: {width: 0.2}
  - type: saturation                      # valve flow limit (EfficientTrack: flat above ~65 % opening)
    options: {shape: hard}
    joints:
      swing: {max_speed: 0.8}
      boom: {max_speed: 0.5}
      stick: {max_speed: 0.76}
      bucket: {max_speed: 1.1}
  - type: asymmetry                       # rod/piston area ratio; gravity helps boom-down
    joints:
      boom: {gain_pos: 0.72, gain_neg: 1.26}
      stick: {gain_pos: 1.08, gain_neg: 0.83}
      bucket: {gain_pos: 1.0, gain_neg: 0.91}
  - type: payload                         # per m^3 of soil in the bucket (full bucket ~1.2 m^3)
    joints:
      boom: {k_pos: 0.2, k_neg: -0.08}   # lifting 14 % slower with a full bucket, lowering 6 % faster
      bucket: {k_pos: 0.05, k_neg: 0.05}
  - type: oil_temperature                 # speed ~ viscosity^-n (ISO VG 46, Reynolds' law); exactly 1 at 50 degC,
    options: {ref_c: 50.0, beta: 0.032}   # the virtual excavator's default (warm, thermostat-held) temperature:
    joints:                               # at 15 degC 0.71-0.76 of the speed, at 70 degC 1.17-1.21
      all: {n: 0.25}
      swing: {n: 0.3}
      boom: {n: 0.3}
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
