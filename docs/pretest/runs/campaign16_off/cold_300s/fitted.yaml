name: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise
description: 'fitted by exact model fit: linear+delay+lag+dead_zone+saturation+asymmetry+payload+flow_sharing+noise'
dt: 0.1
payload_unit: m3
base:
  unit: rad_per_step
  step_s: 0.1
  neutral_hold: true
  joints:
    swing: {a: -1.0395193132313513e-05, b: 0.08514823681491696}
    boom: {a: 6.678355730131415e-06, b: -0.05473089226295105}
    stick: {a: -8.960768426611891e-06, b: 0.07341860442782976}
    bucket: {a: 1.266818256979893e-05, b: -0.10376891992184323}
effects:
- type: delay
  joints:
    swing: {delay_s: 0.3499371715443291}
    boom: {delay_s: 0.2501368530274546}
    stick: {delay_s: 0.2501926780727902}
    bucket: {delay_s: 0.2496261272069133}
- type: lag
  joints:
    swing: {tau_s: 0.25019362590442723}
    boom: {tau_s: 0.24941110089226942}
    stick: {tau_s: 0.24943573542089054}
    bucket: {tau_s: 0.25047826245557103}
- type: dead_zone
  joints:
    swing: {width: 0.219651859866788}
    boom: {width: 0.15069537364290728}
    stick: {width: 0.18031341731667563}
    bucket: {width: 0.20008580253195846}
- type: saturation
  options: {shape: hard}
  joints:
    swing: {max_speed: 0.6395493533782859}
    boom: {max_speed: 0.3901501814385775}
    stick: {max_speed: 0.5323939447752214}
    bucket: {max_speed: 0.7611222633632331}
- type: asymmetry
  joints:
    swing: {gain_pos: 0.9995437040126673, gain_neg: 1.0}
    boom: {gain_pos: 0.8198016268301737, gain_neg: 1.0}
    stick: {gain_pos: 1.1731399708519654, gain_neg: 1.0}
    bucket: {gain_pos: 1.1986442718499495, gain_neg: 1.0}
- type: payload
  joints:
    swing: {k_pos: -0.0008777216687408051, k_neg: -0.000585818342897319}
    boom: {k_pos: 0.1210259914925901, k_neg: -0.048344007972012666}
    stick: {k_pos: -0.0005311524567689947, k_neg: -0.0016780175697191416}
    bucket: {k_pos: 0.05010112396411022, k_neg: 0.05028460515604898}
- type: flow_sharing
  params: {pump_lpm: 430.0}
  joints:
    swing: {lpm_per_rad_s: 198.8174874944155}
    boom: {lpm_per_rad_s: 701.368221383471}
    stick: {lpm_per_rad_s: 420.5157352116332}
    bucket: {lpm_per_rad_s: 180.1238474100156}
- type: noise
  options: {seed: 0}
  joints:
    swing: {std: 0.00047527745784618764}
    boom: {std: 0.0010085406598525737}
    stick: {std: 0.000983487460445958}
    bucket: {std: 0.00101893771763422}
