name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0377971607561155e-05, b: 0.08499416170237606}
    boom: {a: 6.633013062675136e-06, b: -0.05439319840201005}
    stick: {a: -8.985363333512568e-06, b: 0.07358557316367616}
    bucket: {a: 1.2690088574025278e-05, b: -0.10395711032381451}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.34964845488170565}
    boom: {delay_s: 0.2509003353031489}
    stick: {delay_s: 0.2502750807786003}
    bucket: {delay_s: 0.24857133797241412}
- type: lag
  joints:
    swing: {tau_s: 0.25001727857957423}
    boom: {tau_s: 0.24729330295608887}
    stick: {tau_s: 0.24920464155318978}
    bucket: {tau_s: 0.25091254370094623}
- type: dead_zone
  joints:
    swing: {width: 0.2197996388795992}
    boom: {width: 0.14914013168840232}
    stick: {width: 0.18036555349509623}
    bucket: {width: 0.20034101386114547}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6404308757810129}
    boom: {max_speed: 0.3907263336975968}
    stick: {max_speed: 0.5302859254874849}
    bucket: {max_speed: 0.7610059158751262}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0020216640085258, gain_neg: 1.0}
    boom: {gain_pos: 0.8205712229053942, gain_neg: 1.0}
    stick: {gain_pos: 1.1707934142017522, gain_neg: 1.0}
    bucket: {gain_pos: 1.1995954062335745, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0007538869120138828, k_neg: -0.0028786436202305216}
    boom: {k_pos: 0.12105658578337772, k_neg: -0.04879647635087371}
    stick: {k_pos: -0.005629210135463583, k_neg: 0.0042411078903904316}
    bucket: {k_pos: 0.051746130665332464, k_neg: 0.051204399734001954}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 199.37008570532169}
    boom: {lpm_per_rad_s: 699.800563476678}
    stick: {lpm_per_rad_s: 419.2916397880809}
    bucket: {lpm_per_rad_s: 182.41760060446114}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004901195155889948}
    boom: {std: 0.0009750344030373395}
    stick: {std: 0.0010049673682912235}
    bucket: {std: 0.0009514237702825956}
