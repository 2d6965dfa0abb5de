# sim_excavator (src/exact_ros/exact_ros/nodes/sim_excavator.py): the simulated excavator for offline pretesting.
#   ros2 run exact_ros sim_excavator --ros-args --params-file params/ros/sim_excavator.yaml
# Topics are the schema's (/excavator/joint_states, /excavator/valve_cmd, ...); remap with -r.
# Every parameter of the node is listed here (a test checks it); all are read-only; units in brackets.
sim_excavator:
  ros__parameters:
    valve_model: realistic            # params/plants name (realistic; paper_linear = ExACT Eq. 1 only) or a fitted YAML
    command_source: valve_topic       # valve_topic (/excavator/valve_cmd) | can (valve frames) | joint_target
    lockstep: false                   # true: one step per received command (deterministic); false: 10 Hz timer
    command_timeout_s: 0.5            # [s] a command older than this -> neutral; 0 = hold until the next
    initial_joints: []                # [rad] swing, boom, stick, bucket; [] = replay bag's first state, else rest pose
    sensors: none                     # none | render (virtual camera, LiDAR, elevation) | replay (replay_bag)
    replay_bag: ''                    # recorded episode for sensors: replay (the paper's pretesting protocol)
    replay_topics: [/camera/front/image_raw/compressed, /elevation/dig, /elevation/dump]
    resolution: [480, 640]            # [px] height, width of rendered camera and elevation images
    lidar_beams: []                   # rendered LiDAR channels, azimuth samples; [] = params/machine/sensors.yaml
    lidar_every: 1                    # [steps] rendered /lidar/points every n-th step; 0 = never
    publish_elevation: true           # false: elevation_map_cropper makes /elevation/* from /lidar/points
    jpeg_quality: 90                  # rendered camera JPEG quality [1..100]
    seed: 0                           # sensor noise
    sensor_qos: best_effort           # best_effort (qos_profile_sensor_data) | reliable (lockstep tests)
    wait_for_subscribers: 1           # lockstep: joint-state subscribers before the initial state is published
    can_interface: virtual            # command_source: can; python-can interface (virtual: same process only)
    can_channel: can0
    dbc_file: ''                      # '' = params/can/exact_excavator.dbc
    can_poll_rate_hz: 200.0           # [Hz] bus polling
    rc_mode: 'off'                    # simulated RC on the bus: off | hold (enable held) | on_ready (pressed when the bridge is ready)
    publish_tf: true                  # /robot_description, /tf_static, /tf of the joints (its own state_publisher)
