# Simulated work site: exact.world.worksite.WorksiteConfig. Lengths [m], angles [rad], volumes [m^3].
# World frame: origin on the ground at the swing axis, x forward at swing 0, y left, z up.
terrain:
  half_size: 12.0            # the height grid covers [-12, 12] m in x and y
  cell: 0.10                 # cell size [m]
  seed: 0                    # ground undulation and soil bumps
  ground_roughness: 0.04     # [m]
  ground_wavelength: 6.0     # [m]
  # zones: centre, length along u, width along v, yaw of u from world x (u = image top in elevation maps)
  dig_zone: {center_x: 7.0, center_y: 0.0, length: 3.0, width: 4.0, yaw: 0.0}
  dump_zone: {center_x: 0.0, center_y: 6.5, length: 3.0, width: 4.0, yaw: 1.5707963267948966}  # swing +90 deg
  soil_mound_height: 0.25    # loose soil heaped in the dig zone [m]
  soil_mound_taper: 0.60     # its sloping rim [m]
  soil_roughness: 0.05       # bumps on it [m]
  loose_depth: 1.20          # diggable soil below the ground in the dig zone [m]
  cone: {x: 6.5, y: -3.0, height: 0.70, base_radius: 0.18, top_radius: 0.03}
soil:
  repose_angle: 0.6108652381980153   # 35 deg
  edge_depth: 0.30                   # cutting footprint along the arm plane [m] (width = bucket_width)
  dump_angle: 0.4363323129985824     # 25 deg: pour when the mouth faces further down than this
  dump_ramp: 0.4363323129985824      # pour rate reaches pour_rate 25 deg further
  pour_rate: 2.5                     # [m^3/s]
  pour_footprint: [0.8, 1.0]         # along, across the arm plane [m]
  relax_iterations: 4                # angle-of-repose sweeps per step
  relax_rate: 0.25
  settle_tolerance: 0.001            # [m]
  max_sweep_samples: 48
