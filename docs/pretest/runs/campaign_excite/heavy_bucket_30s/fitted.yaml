name: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+flow_sharing'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4182142622674564e-05, b: 0.11587182759316238}
    boom: {a: 1.0843260179868782e-05, b: -0.08872788272387136}
    stick: {a: -1.1177413467213895e-05, b: 0.09182509707008733}
    bucket: {a: 1.592831359218881e-05, b: -0.130426550395298}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.4515713876637411}
    boom: {delay_s: 0.2596140619464257}
    stick: {delay_s: 0.20264087520558824}
    bucket: {delay_s: 0.1991966024703671}
- type: lag
  joints:
    swing: {tau_s: 0.0}
    boom: {tau_s: 0.0}
    stick: {tau_s: 0.14577422848524146}
    bucket: {tau_s: 0.1460380111456406}
- type: dead_zone
  joints:
    swing: {width: 0.22149434380116934}
    boom: {width: 0.16302258041788298}
    stick: {width: 0.1847144692709406}
    bucket: {width: 0.19806275234701246}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.763977854184906}
    boom: {max_speed: 0.6119420102987735}
    stick: {max_speed: 0.6579004101832134}
    bucket: {max_speed: 0.9458428439533751}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0090426645261557, gain_neg: 1.0}
    boom: {gain_pos: 0.48346887093597335, gain_neg: 1.0}
    stick: {gain_pos: 1.23435891957331, gain_neg: 1.0}
    bucket: {gain_pos: 1.1136972622305314, gain_neg: 1.0}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 237.09859015225865}
    boom: {lpm_per_rad_s: 707.6870041646323}
    stick: {lpm_per_rad_s: 397.0145297430104}
    bucket: {lpm_per_rad_s: 171.4229742887097}
