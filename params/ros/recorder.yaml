# recorder (src/exact_ros/exact_ros/nodes/recorder.py): record the schema topics into one episode bag.
#   ros2 run exact_ros recorder --ros-args --params-file params/ros/recorder.yaml -p output:=bags/new/episode_000
# After a SIGKILL: python -m exact.io.recording recover bags/new/episode_000
# Every parameter of the node is listed here (a test checks it); all are read-only; units in brackets.
recorder:
  ros__parameters:
    output: ''                        # the bag folder to create (required)
    topics:                           # schema topics, or /topic=pkg/msg/Type
      - /excavator/joint_states
      - /excavator/valve_cmd
      - /excavator/oil_temperature
      - /excavator/payload
      - /excavator/joint_target
      - /rc/valve_cmd
      - /camera/front/image_raw/compressed
      - /lidar/points
      - /elevation/dig
      - /elevation/dump
    overwrite: false                  # replace an existing finished bag (never an unfinished one)
    flush_period_s: 0.5               # [s] data on disk at least this often: a SIGKILL loses at most this much
    fsync: false                      # also fsync each flush (power-cut safe)
    discovery_period_s: 0.2           # [s] look for publishers of unsubscribed topics
    qos_depth: 100
    record_tf: true                   # also record /tf and /tf_static (sensor frames resolve to base_link)
