name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0377971606243305e-05, b: 0.08499416169015}
    boom: {a: 6.633013062591364e-06, b: -0.05439319840140759}
    stick: {a: -8.98536333304743e-06, b: 0.07358557315983505}
    bucket: {a: 1.2690088574250972e-05, b: -0.1039571103254468}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.3496484548854691}
    boom: {delay_s: 0.2509003353022017}
    stick: {delay_s: 0.25027508078059135}
    bucket: {delay_s: 0.2485713379715656}
- type: lag
  joints:
    swing: {tau_s: 0.25001727857128203}
    boom: {tau_s: 0.24729330295573088}
    stick: {tau_s: 0.2492046415488538}
    bucket: {tau_s: 0.2509125437029586}
- type: dead_zone
  joints:
    swing: {width: 0.21979963887470344}
    boom: {width: 0.14914013168736726}
    stick: {width: 0.18036555348927025}
    bucket: {width: 0.2003410138628631}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6404308757749129}
    boom: {max_speed: 0.39072633369209114}
    stick: {max_speed: 0.5302859254571424}
    bucket: {max_speed: 0.7610059158857597}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0020216641628745, gain_neg: 1.0}
    boom: {gain_pos: 0.8205712229125208, gain_neg: 1.0}
    stick: {gain_pos: 1.1707934141920275, gain_neg: 1.0}
    bucket: {gain_pos: 1.1995954062155778, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0007538868721903324, k_neg: -0.0028786436710078666}
    boom: {k_pos: 0.12105658576715546, k_neg: -0.04879647635399439}
    stick: {k_pos: -0.005629210278308407, k_neg: 0.004241107771843192}
    bucket: {k_pos: 0.05174613066879745, k_neg: 0.051204399737551885}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 199.37008569750023}
    boom: {lpm_per_rad_s: 699.8005634817688}
    stick: {lpm_per_rad_s: 419.29163978467176}
    bucket: {lpm_per_rad_s: 182.41760060502494}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004901195155638227}
    boom: {std: 0.0009750344030349863}
    stick: {std: 0.001004967368286136}
    bucket: {std: 0.0009514237702831071}
