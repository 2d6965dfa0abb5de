name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0348285548013078e-05, b: 0.0847199146225385}
    boom: {a: 6.636163938179775e-06, b: -0.05439022560095939}
    stick: {a: -8.986174423952548e-06, b: 0.07365003053493904}
    bucket: {a: 1.2702523490345063e-05, b: -0.10396286871267198}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.34953116731466494}
    boom: {delay_s: 0.25201547638847094}
    stick: {delay_s: 0.2505382796388045}
    bucket: {delay_s: 0.24818536139074562}
- type: lag
  joints:
    swing: {tau_s: 0.25049003214434057}
    boom: {tau_s: 0.24499131606377555}
    stick: {tau_s: 0.24868563825733425}
    bucket: {tau_s: 0.2515195770709688}
- type: dead_zone
  joints:
    swing: {width: 0.22004832694398774}
    boom: {width: 0.14989857322390626}
    stick: {width: 0.1810808507082483}
    bucket: {width: 0.20004828607306044}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6392520114018625}
    boom: {max_speed: 0.38935184456244626}
    stick: {max_speed: 0.5314839900780348}
    bucket: {max_speed: 0.7617600230088597}
- type: asymmetry
  joints:
    swing: {gain_pos: 1.0059501678008342, gain_neg: 1.0}
    boom: {gain_pos: 0.821931608720345, gain_neg: 1.0}
    stick: {gain_pos: 1.1680268537070373, gain_neg: 1.0}
    bucket: {gain_pos: 1.1962558385251107, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0009618742075824132, k_neg: -0.0029031822175349287}
    boom: {k_pos: 0.1219323850598824, k_neg: -0.05072724282577133}
    stick: {k_pos: -0.006280178069707735, k_neg: -0.00366970663880276}
    bucket: {k_pos: 0.07548375315180811, k_neg: 0.050454944283164015}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 197.9204425612469}
    boom: {lpm_per_rad_s: 712.0797760397696}
    stick: {lpm_per_rad_s: 418.4718940388301}
    bucket: {lpm_per_rad_s: 178.48049908057044}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004747180004982308}
    boom: {std: 0.0010510476755295573}
    stick: {std: 0.0009939277154762973}
    bucket: {std: 0.0009115612340931322}
