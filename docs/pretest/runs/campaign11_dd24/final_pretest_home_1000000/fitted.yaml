name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4644236771183937e-05, b: 0.11998428180066517}
    boom: {a: 9.363818941643325e-06, b: -0.07673099176905979}
    stick: {a: -1.1812125636528782e-05, b: 0.09672442168443798}
    bucket: {a: 1.666112287403697e-05, b: -0.13647012223256835}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.30000000000000004}
    boom: {delay_s: 0.2}
    stick: {delay_s: 0.2}
    bucket: {delay_s: 0.2}
- type: lag
  joints:
    swing: {tau_s: 0.14997934967412982}
    boom: {tau_s: 0.14999114061723706}
    stick: {tau_s: 0.15056116780042358}
    bucket: {tau_s: 0.15001004694056796}
- type: dead_zone
  joints:
    swing: {width: 0.2195903215241554}
    boom: {width: 0.14976042803378492}
    stick: {width: 0.18011151081713098}
    bucket: {width: 0.2000554900219056}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.900822109620222}
    boom: {max_speed: 0.5499882395901876}
    stick: {max_speed: 0.6974357866629096}
    bucket: {max_speed: 1.0018926622395632}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9988391461259543, gain_neg: 1.0}
    boom: {gain_pos: 0.8208178991140693, gain_neg: 1.0}
    stick: {gain_pos: 1.174167056021118, gain_neg: 1.0}
    bucket: {gain_pos: 1.1990397609333374, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.00010020352860745229, k_neg: -0.0008661897997478512}
    boom: {k_pos: 0.1221765476462292, k_neg: -0.05279660283700117}
    stick: {k_pos: -6.846532381426245e-05, k_neg: 0.0005785052813757813}
    bucket: {k_pos: 0.05109213193078109, k_neg: 0.05010740501413219}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 201.1689896982398}
    boom: {lpm_per_rad_s: 698.0982068177254}
    stick: {lpm_per_rad_s: 418.9629682740733}
    bucket: {lpm_per_rad_s: 180.98264511256116}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004914900985363224}
    boom: {std: 0.000976554724739313}
    stick: {std: 0.0010057082566276288}
    bucket: {std: 0.0009582999329197389}
