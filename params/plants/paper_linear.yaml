# ExACT paper, Eq. 1: the linear valve-to-joint-velocity model, nothing else.
# Coefficients exactly as published; unit: rad per 0.1 s control step (see exact/hydraulics/base.py for why),
# so full deflection gives swing 0.23, boom 0.11, stick 0.20, bucket 0.48 rad/s.
name: paper_linear
description: ExACT Eq. 1 linear valve model (unit rad per 0.1 s step), no other effect.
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
effects: []
