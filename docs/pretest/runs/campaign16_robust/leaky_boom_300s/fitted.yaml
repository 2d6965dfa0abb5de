name: runs/c16/rob_leaky_300s/round0.yaml+leak@boom,stick+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4653891803788279e-05, b: 0.12004250294475766}
    boom: {a: 9.432919369592365e-06, b: -0.07721110667593942}
    stick: {a: -1.1806505923744503e-05, b: 0.09672822486216859}
    bucket: {a: 1.6649509497797155e-05, b: -0.13636695738575694}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.2998777078553148}
    boom: {delay_s: 0.19863872355699114}
    stick: {delay_s: 0.19983050709073535}
    bucket: {delay_s: 0.20037724629259338}
- type: lag
  joints:
    swing: {tau_s: 0.15009851578800834}
    boom: {tau_s: 0.15087414917992778}
    stick: {tau_s: 0.15005925941244172}
    bucket: {tau_s: 0.1497366771084005}
- type: dead_zone
  joints:
    swing: {width: 0.21979782033732867}
    boom: {width: 0.1504680999948834}
    stick: {width: 0.18003702972785027}
    bucket: {width: 0.1996656400489746}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.9007498888357308}
    boom: {max_speed: 0.5510197125458813}
    stick: {max_speed: 0.6992617880242723}
    bucket: {max_speed: 1.0007676631934106}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9991981072159655, gain_neg: 1.0}
    boom: {gain_pos: 0.8163255395412703, gain_neg: 1.0}
    stick: {gain_pos: 1.1720170546471766, gain_neg: 1.0}
    bucket: {gain_pos: 1.1977759039259774, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: 5.091432370930271e-05, k_neg: -0.00032396246331176624}
    boom: {k_pos: 0.12129230967726423, k_neg: -0.04894748823245152}
    stick: {k_pos: 0.00012513581239458857, k_neg: -0.0008010266715871465}
    bucket: {k_pos: 0.05020862427426839, k_neg: 0.04933475105120509}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 200.44430190873481}
    boom: {lpm_per_rad_s: 699.4716237919337}
    stick: {lpm_per_rad_s: 419.8637297095156}
    bucket: {lpm_per_rad_s: 180.14865103258617}
- type: leak
  joints:
    boom: {drift: -0.0040527824977394595}
    stick: {drift: -0.003007994206176976}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004750381045272778}
    boom: {std: 0.0010072765994590409}
    stick: {std: 0.000983708491406223}
    bucket: {std: 0.0010184473968870597}
