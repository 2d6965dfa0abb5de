# Stand-in machine (issue 13) beyond the library's effects: the realistic machine with worn piston seals in the
# boom and stick cylinders. Oil leaks past the pistons under the arm's weight, so the boom sinks (0.004 rad/s,
# ~2.5 cm/s at the bucket at 7 m) and the stick drifts out (0.003 rad/s) whatever the valve does, also at
# neutral. The drift is the plugin effect LeakyCylinder in leaky_boom.py next to this file: when this machine was
# made no built-in effect moved a joint at neutral (the workbench's diagnose left it "not explained"); the library
# has one now, `leak` (the same constant drift), and the pretest's auto fit finds it here. Both drifts stay below
# the 0.005 rad/s the closed loop counts as standing still. Everything else as realistic.yaml. No demonstration was
# recorded on it.
name: leaky_boom
description: Stand-in machine with leaking boom and stick cylinders (worn piston seals), the arm sinks under its
  own weight, also at neutral (a plugin effect, leaky_boom.py).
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
      swing: {delay_s: 0.3}               # swing motor starts later (large inertia)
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
      swing: {max_speed: 0.9}
      boom: {max_speed: 0.5}
      stick: {max_speed: 0.76}
      bucket: {max_speed: 1.1}
  - type: asymmetry                       # rod/piston area ratio; gravity helps boom-down
    joints:
      boom: {gain_pos: 0.9, gain_neg: 1.1}
      stick: {gain_pos: 1.08, gain_neg: 0.92}
      bucket: {gain_pos: 1.09, gain_neg: 0.91}
  - type: payload                         # per m^3 of soil in the bucket (full bucket ~1.2 m^3)
    joints:
      boom: {k_pos: 0.12, k_neg: -0.05}   # lifting 14 % slower with a full bucket, lowering 6 % faster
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
  - plugin: leaky_boom.py:LeakyCylinder   # after the pump: leakage is not pump flow
    joints:
      boom: {drift: -0.004}               # [rad/s] boom down
      stick: {drift: -0.003}              # [rad/s] stick out
  - type: noise                           # measured positions only (encoder for swing, inclinometers)
    options: {seed: 0}
    joints:
      swing: {std: 0.0005}
      boom: {std: 0.001}
      stick: {std: 0.001}
      bucket: {std: 0.001}
