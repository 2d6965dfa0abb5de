# elevation_map_cropper (src/exact_ros/exact_ros/nodes/elevation_map_cropper.py): /lidar/points -> /elevation/dig,
# /elevation/dump (rgb8 images as the policy reads them). Values = params/machine/worksite.yaml and sensors.yaml.
#   ros2 run exact_ros elevation_map_cropper --ros-args --params-file params/ros/elevation_map_cropper.yaml
# Every parameter of the node is listed here (a test checks it); all are read-only; units in brackets.
elevation_map_cropper:
  ros__parameters:
    dig_zone: [7.0, 0.0, 3.0, 4.0, 0.0]                  # center_x, center_y [m], length (image up), width [m], yaw [rad]
    dump_zone: [0.0, 6.5, 3.0, 4.0, 1.5707963267948966]  # swing +90 deg
    resolution: 0.1                   # [m] grid cell
    reduce: max                       # max | mean | min height of a cell's points
    fill_iterations: 2                # rings of empty cells filled from neighbours
    image_height: 480                 # [px]
    image_width: 640                  # [px]
    z_min: -1.0                       # [m] first colour
    z_max: 1.5                        # [m] last colour
    colormap: jet                     # cv2 colour map
    empty_color: [0, 0, 0]            # RGB of cells without points
    interpolation: linear             # linear | nearest
    world_frame: map                  # clouds in this frame are used as they are
    lidar_frame: lidar                # clouds in this frame are moved to the world with the swing joint
    max_joint_gap_s: 0.25             # [s] swing interpolated only between joint states this close
    max_pending: 5                    # LiDAR-frame clouds waiting for a newer joint state
    machine_file: ''                  # LiDAR mount; '' = params/machine/excavator_21t.yaml
    sensor_qos: best_effort           # best_effort (qos_profile_sensor_data) | reliable
    use_tf: true                      # LiDAR pose from /tf + /tf_static when they join lidar to map (else machine_file + swing)
