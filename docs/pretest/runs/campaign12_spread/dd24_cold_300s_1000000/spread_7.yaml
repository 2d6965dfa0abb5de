name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0399834832786928e-05, b: 0.08519036474824675}
    boom: {a: 6.6780554785459645e-06, b: -0.054704825756159564}
    stick: {a: -8.979390752154334e-06, b: 0.07359473759823314}
    bucket: {a: 1.2670248602065817e-05, b: -0.10376298058209028}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.34987322267130455}
    boom: {delay_s: 0.2503947684729448}
    stick: {delay_s: 0.25031690185705807}
    bucket: {delay_s: 0.25004718983937113}
- type: lag
  joints:
    swing: {tau_s: 0.2498743480210426}
    boom: {tau_s: 0.24855100164538163}
    stick: {tau_s: 0.2489638531819679}
    bucket: {tau_s: 0.25029700927773635}
- type: dead_zone
  joints:
    swing: {width: 0.21990272948388268}
    boom: {width: 0.1496632543836822}
    stick: {width: 0.18061305110154466}
    bucket: {width: 0.20011772856899102}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6398410384593851}
    boom: {max_speed: 0.3900002510668962}
    stick: {max_speed: 0.5326549614853607}
    bucket: {max_speed: 0.7617006825979193}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9991474796102265, gain_neg: 1.0}
    boom: {gain_pos: 0.8180345544069683, gain_neg: 1.0}
    stick: {gain_pos: 1.1709469057768376, gain_neg: 1.0}
    bucket: {gain_pos: 1.198184019785373, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0009336609182083802, k_neg: -0.0003517745660571744}
    boom: {k_pos: 0.12012694026252248, k_neg: -0.04798568022779736}
    stick: {k_pos: -0.0015386371148099903, k_neg: -0.0008980149030040888}
    bucket: {k_pos: 0.05049268198874758, k_neg: 0.050347500101406165}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 200.30323983509822}
    boom: {lpm_per_rad_s: 698.8648827264358}
    stick: {lpm_per_rad_s: 421.7436484940878}
    bucket: {lpm_per_rad_s: 178.83049586478307}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004537781506248831}
    boom: {std: 0.0010041077534102445}
    stick: {std: 0.0010093989259010768}
    bucket: {std: 0.000998922784408445}
