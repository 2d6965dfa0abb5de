name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4932057463851989e-05, b: 0.1221781382279129}
    boom: {a: 9.44275134744368e-06, b: -0.07734678761763744}
    stick: {a: -1.1794555069585724e-05, b: 0.09669570408283193}
    bucket: {a: 1.6652232215908753e-05, b: -0.13637769917519055}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.19980158602738882}
    boom: {delay_s: 0.11976966234136638}
    stick: {delay_s: 0.12009441832526781}
    bucket: {delay_s: 0.11912810392432435}
- type: lag
  joints:
    swing: {tau_s: 0.08140329739892682}
    boom: {tau_s: 0.07920048905946131}
    stick: {tau_s: 0.0801116599575247}
    bucket: {tau_s: 0.08102344040062294}
- type: dead_zone
  joints:
    swing: {width: 0.18449122667024262}
    boom: {width: 0.1109577660037018}
    stick: {width: 0.14015930464557314}
    bucket: {width: 0.15961008243631353}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.04600103402613709}
    boom: {max_speed: 0.5983690348612047}
    stick: {max_speed: 0.7592715087924979}
    bucket: {max_speed: 1.0837192726854166}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0058561298943074, gain_neg: 1.0}
    boom: {gain_pos: 0.812830656483544, gain_neg: 1.0}
    stick: {gain_pos: 1.170005935295397, gain_neg: 1.0}
    bucket: {gain_pos: 1.1950972276052167, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: 0.005935615223716339, k_neg: -0.016581726455650578}
    boom: {k_pos: 0.10468849195464743, k_neg: -0.04129498260198531}
    stick: {k_pos: -0.0030992207950566453, k_neg: -0.006545207490506442}
    bucket: {k_pos: 0.046236459149983214, k_neg: 0.03106359164078276}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 170.61790741286003}
    boom: {lpm_per_rad_s: 602.8775352240256}
    stick: {lpm_per_rad_s: 361.5253454089421}
    bucket: {lpm_per_rad_s: 155.35611656530165}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0007188538281482751}
    boom: {std: 0.0010545496732139057}
    stick: {std: 0.000994107469371337}
    bucket: {std: 0.0009215685755722342}
