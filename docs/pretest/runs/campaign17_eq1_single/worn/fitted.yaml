name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.4645053843307764e-05, b: 0.11997775463268179}
    boom: {a: 9.408591212821741e-06, b: -0.07707759248063208}
    stick: {a: -1.1769346240449721e-05, b: 0.09627566821834428}
    bucket: {a: 1.6664729492514723e-05, b: -0.13644899218716203}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.4}
    boom: {delay_s: 0.30000000000000004}
    stick: {delay_s: 0.30000000000000004}
    bucket: {delay_s: 0.30000000000000004}
- type: lag
  joints:
    swing: {tau_s: 0.20019941445330003}
    boom: {tau_s: 0.2011348613132693}
    stick: {tau_s: 0.2001454556148731}
    bucket: {tau_s: 0.19992546458662114}
- type: dead_zone
  joints:
    swing: {width: 0.26965185259989377}
    boom: {width: 0.19972351634398314}
    stick: {width: 0.23012664822498813}
    bucket: {width: 0.24968665838422813}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.7653211320840546}
    boom: {max_speed: 0.466565907576912}
    stick: {max_speed: 0.5877501094335541}
    bucket: {max_speed: 0.8508536469092772}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.998930379674039, gain_neg: 1.0}
    boom: {gain_pos: 0.8194197968684053, gain_neg: 1.0}
    stick: {gain_pos: 1.1853619053686306, gain_neg: 1.0}
    bucket: {gain_pos: 1.1979296294535882, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0007389842673767731, k_neg: 0.0032913665522668846}
    boom: {k_pos: 0.11905498935604586, k_neg: -0.05562010452098312}
    stick: {k_pos: 0.000819453178804423, k_neg: -0.0030918275366392887}
    bucket: {k_pos: 0.052023940503926225, k_neg: 0.0506180081485929}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 248.8969917005455}
    boom: {lpm_per_rad_s: 876.3818817346502}
    stick: {lpm_per_rad_s: 524.9757472351317}
    bucket: {lpm_per_rad_s: 225.55813163689663}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.0004922255948036696}
    boom: {std: 0.0009743616753747931}
    stick: {std: 0.0010050878462968926}
    bucket: {std: 0.000957271151235999}
