name: linear
description: 'fitted by exact model fit: linear'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -5.38273219752316e-06, b: 0.04779092792889838}
    boom: {a: 3.1740277379135925e-06, b: -0.02671749676196521}
    stick: {a: -4.157660139695827e-06, b: 0.033805742676977495}
    bucket: {a: 7.524308487444356e-06, b: -0.0580458572372187}
effects: []
