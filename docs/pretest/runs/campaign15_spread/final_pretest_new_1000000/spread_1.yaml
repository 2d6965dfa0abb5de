name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.49735734060765e-05, b: 0.12257231645222771}
    boom: {a: 9.324625301072674e-06, b: -0.07657509162394198}
    stick: {a: -1.1853588788884232e-05, b: 0.09722422854742814}
    bucket: {a: 1.6698229228711115e-05, b: -0.13680302631726957}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.19952711955094019}
    boom: {delay_s: 0.11832189457166413}
    stick: {delay_s: 0.1201683503456025}
    bucket: {delay_s: 0.12064442499636087}
- type: lag
  joints:
    swing: {tau_s: 0.08132841575360335}
    boom: {tau_s: 0.08317170420849579}
    stick: {tau_s: 0.07845416394039595}
    bucket: {tau_s: 0.07854128241761617}
- type: dead_zone
  joints:
    swing: {width: 0.18466213048418037}
    boom: {width: 0.10839265757235325}
    stick: {width: 0.14024743430664352}
    bucket: {width: 0.16027665695149373}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.049154564542220114}
    boom: {max_speed: 0.5860264291409998}
    stick: {max_speed: 0.7660360397098979}
    bucket: {max_speed: 1.0858969273823738}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0025060059235995, gain_neg: 1.0}
    boom: {gain_pos: 0.8326225741260668, gain_neg: 1.0}
    stick: {gain_pos: 1.160017929392251, gain_neg: 1.0}
    bucket: {gain_pos: 1.1943235610678045, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: 0.006003727182825314, k_neg: -0.013680677205088351}
    boom: {k_pos: 0.11529100020134703, k_neg: -0.0485476001513794}
    stick: {k_pos: -0.00453105140782388, k_neg: 0.00041776126035651055}
    bucket: {k_pos: 0.04782982883773564, k_neg: 0.03358705730003867}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 169.2778135564794}
    boom: {lpm_per_rad_s: 605.4941830043141}
    stick: {lpm_per_rad_s: 361.64972885580494}
    bucket: {lpm_per_rad_s: 155.91724899307957}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.000715830786844612}
    boom: {std: 0.000920843443982707}
    stick: {std: 0.0009954422692408104}
    bucket: {std: 0.0010243162716975856}
