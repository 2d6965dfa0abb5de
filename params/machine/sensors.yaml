# Simulated sensors: exact.world.worksite.SensorsConfig. Mount poses are in excavator_21t.yaml.
# Angles [rad], distances [m], colours RGB.
camera:
  width: 640
  height: 480
  hfov: 1.5707963267948966   # 90 deg
  near: 0.25
  max_distance: 150.0
  fog_distance: 150.0
  step_scale: 1.0            # terrain sampling step multiplier (larger: faster, coarser)
  sun_azimuth: 2.356194490192345    # 135 deg from world x
  sun_elevation: 0.8726646259971648 # 50 deg
  ambient: 0.45
  ground_color: [132, 128, 104]
  soil_color: [124, 90, 62]
  sky_horizon: [198, 214, 232]
  sky_zenith: [92, 140, 210]
  texture: 0.06
  seed: 0
lidar:
  channels: 128
  elevation_min: -0.7853981633974483  # -45 deg
  elevation_max: 0.2617993877991494   # +15 deg
  azimuth_samples: 1024
  azimuth_fov: 6.283185307179586
  min_range: 0.5
  max_range: 80.0
  range_noise: 0.02
  dropout: 0.0
  seed: 0
elevation:                   # dig/dump zone maps as the policy reads them
  resolution: 0.10
  reduce: max
  fill_iterations: 2
  image_width: 640
  image_height: 480
  z_min: -1.0
  z_max: 1.5
  colormap: jet
  empty_color: [0, 0, 0]
  interpolation: linear
