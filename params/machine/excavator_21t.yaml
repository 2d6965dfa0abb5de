# Virtual 21.5 t hydraulic excavator (CAT 320 / Volvo EC240 class): exact.machine.ExcavatorParams.
# Lengths [m], angles [rad], speeds [rad/s]. Joint order: swing, boom, stick, bucket.
# Angle conventions: see exact/machine/kinematics.py (boom from horizontal, stick relative to boom,
# bucket relative to stick; positive stick/bucket fold the arm in / curl the bucket).
name: excavator_21t
mass: 21500.0                     # operating mass [kg] (informational)
boom_foot_x: 0.40                 # boom foot pin forward of the swing axis [m]
boom_foot_z: 2.00                 # boom foot pin height above ground [m]
boom_length: 5.70                 # boom foot pin -> stick pin [m]
stick_length: 2.90                # stick pin -> bucket pin [m]
bucket_length: 1.50               # bucket pin -> cutting edge (tip radius) [m]
bucket_width: 1.20                # [m]
bucket_capacity: 1.00             # heaped [m^3]
joint_min: [-3.141592653589793, -1.05, 0.68, -0.96]   # swing may be -.inf (unlimited)
joint_max: [3.141592653589793, 0.79, 2.76, 2.19]
max_speed: [1.2, 0.5, 0.8, 1.3]   # [rad/s]
rest_pose: [0.0, 0.48, 1.57, 1.51] # [rad]: bucket curled, tip about (5.5, 0, 1.3) m
boom_section: [0.60, 0.75]        # width across the arm plane, height in the plane [m]
stick_section: [0.45, 0.55]
# bucket side profile (a along pin->tip, b towards the back of the bucket) [m], convex, pin first, tip last
bucket_profile: [[0.0, 0.0], [0.15, 0.55], [0.60, 0.85], [1.15, 0.70], [1.50, 0.0]]
camera_mount:                     # front camera on the cab, in the cab frame; pitch > 0 looks down
  {x: 0.55, y: 1.05, z: 2.85, roll: 0.0, pitch: 0.30, yaw: -0.05}
lidar_mount:                      # LiDAR on the cab roof (level; yaw only)
  {x: 0.30, y: 0.95, z: 3.30, roll: 0.0, pitch: 0.0, yaw: 0.0}
