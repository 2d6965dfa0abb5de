# The "machine" of the workbench walkthrough (README): Eq. 1 with delays, dead zones, a saturation and an
# effect no built-in candidate has (stick_reach.py, next to this file). Record it with
#   exact model excite bags/sample --plant src/exact/exact/workbench/examples/sample_plant.yaml
# and pretend not to know what is in it.
name: workbench_sample
description: Eq. 1 + delays, dead zones, bucket saturation, boom slowed by the stick reach, sensor noise.
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -2.8227e-6, b: 2.3118e-2}
    boom: {a: 1.3736e-6, b: -1.1250e-2}
    stick: {a: -2.4656e-6, b: 2.0193e-2}
    bucket: {a: 5.8151e-6, b: -4.7625e-2}
effects:
  - type: delay
    joints:
      swing: {delay_s: 0.3}
      stick: {delay_s: 0.2}
      bucket: {delay_s: 0.2}
  - type: dead_zone
    joints:
      boom: {width: 0.12}
      stick: {width: 0.18}
  - type: saturation
    joints:
      bucket: {max_speed: 0.3}
  - plugin: stick_reach.py:StickReach
    joints:
      boom: {k: 0.4}
  - type: noise
    options: {seed: 0}
    joints:
      swing: {std: 0.0005}
      boom: {std: 0.001}
      stick: {std: 0.001}
      bucket: {std: 0.001}
