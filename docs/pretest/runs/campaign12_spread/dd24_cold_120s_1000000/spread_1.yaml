name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0414073633136083e-05, b: 0.08531532079221772}
    boom: {a: 6.643014917329879e-06, b: -0.05444213890998339}
    stick: {a: -8.968537873518858e-06, b: 0.07336480863120418}
    bucket: {a: 1.2716694495073351e-05, b: -0.10420024015953429}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.3499046510156501}
    boom: {delay_s: 0.25084230368773924}
    stick: {delay_s: 0.25047822991216695}
    bucket: {delay_s: 0.2482148484596971}
- type: lag
  joints:
    swing: {tau_s: 0.24938271850192872}
    boom: {tau_s: 0.2475209037607471}
    stick: {tau_s: 0.2483759989107728}
    bucket: {tau_s: 0.251305419043017}
- type: dead_zone
  joints:
    swing: {width: 0.21997735097083276}
    boom: {width: 0.14906796820591678}
    stick: {width: 0.17993875904689127}
    bucket: {width: 0.2008284894812471}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.642837566887511}
    boom: {max_speed: 0.39158552291754184}
    stick: {max_speed: 0.5293364430785089}
    bucket: {max_speed: 0.7613270622951828}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9980980301808355, gain_neg: 1.0}
    boom: {gain_pos: 0.8162029106920251, gain_neg: 1.0}
    stick: {gain_pos: 1.1758679066022184, gain_neg: 1.0}
    bucket: {gain_pos: 1.1995727278283264, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: 0.0006597675401923288, k_neg: 0.0047523223588034815}
    boom: {k_pos: 0.1180338909645951, k_neg: -0.04586364484008505}
    stick: {k_pos: -0.00325599068586402, k_neg: 0.01110843891342161}
    bucket: {k_pos: 0.077425750831592, k_neg: 0.053776227196268976}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 204.4315695000555}
    boom: {lpm_per_rad_s: 698.6063220222957}
    stick: {lpm_per_rad_s: 416.25333446601013}
    bucket: {lpm_per_rad_s: 178.0872658971457}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004786989132609284}
    boom: {std: 0.0009197913305770281}
    stick: {std: 0.0009941998806209564}
    bucket: {std: 0.0010143893020232466}
