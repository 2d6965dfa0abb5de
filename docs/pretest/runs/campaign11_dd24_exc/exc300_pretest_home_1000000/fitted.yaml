name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.465379876657691e-05, b: 0.12002047473561878}
    boom: {a: 9.39402222064886e-06, b: -0.07694519233757131}
    stick: {a: -1.1789844782174962e-05, b: 0.0965700119688283}
    bucket: {a: 1.667638563712784e-05, b: -0.1365990752041537}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.30000000000000004}
    boom: {delay_s: 0.2}
    stick: {delay_s: 0.19999996429237224}
    bucket: {delay_s: 0.2}
- type: lag
  joints:
    swing: {tau_s: 0.15009734596680221}
    boom: {tau_s: 0.15040984233836258}
    stick: {tau_s: 0.1500386278233339}
    bucket: {tau_s: 0.15028234396520837}
- type: dead_zone
  joints:
    swing: {width: 0.21985085879082913}
    boom: {width: 0.14999221428246798}
    stick: {width: 0.17950886536165822}
    bucket: {width: 0.19998541450000998}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.9000405184083478}
    boom: {max_speed: 0.5502502987069768}
    stick: {max_speed: 0.6990527545642933}
    bucket: {max_speed: 1.0011320675364377}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9998334764629132, gain_neg: 1.0}
    boom: {gain_pos: 0.8195083019078678, gain_neg: 1.0}
    stick: {gain_pos: 1.17387375967599, gain_neg: 1.0}
    bucket: {gain_pos: 1.1974572140556297, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -6.224838725006644e-05, k_neg: -0.000240011117469379}
    boom: {k_pos: 0.12213569507232964, k_neg: -0.05144433636976291}
    stick: {k_pos: 0.0005317554507758626, k_neg: -0.00019827256425217487}
    bucket: {k_pos: 0.049964287478829555, k_neg: 0.0506231786560124}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 199.99185034825626}
    boom: {lpm_per_rad_s: 699.7479384993928}
    stick: {lpm_per_rad_s: 420.26628103020283}
    bucket: {lpm_per_rad_s: 179.9385215599011}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004756243143261699}
    boom: {std: 0.0010087119921752435}
    stick: {std: 0.0009833617867517812}
    bucket: {std: 0.0010193078439982683}
