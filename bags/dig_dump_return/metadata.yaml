rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 37700000000
  files:
  - duration:
      nanoseconds: 37700000000
    message_count: 2287
    path: episode_000.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
  message_count: 2287
  relative_file_paths:
  - episode_000.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 378
    topic_metadata:
      name: /excavator/joint_states
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 378
    topic_metadata:
      name: /excavator/valve_cmd
      offered_qos_profiles: []
      serialization_format: cdr
      type: exact_msgs/msg/ValveCommand
      type_description_hash: 
        RIHS01_ba25d7e3a1d818471565fc899b7419b2bdde66851448aa56e2c68f5d481cd800
  - message_count: 378
    topic_metadata:
      name: /excavator/joint_target
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 378
    topic_metadata:
      name: /camera/front/image_raw/compressed
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/CompressedImage
      type_description_hash: 
        RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a
  - message_count: 19
    topic_metadata:
      name: /lidar/points
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/PointCloud2
      type_description_hash: 
        RIHS01_9198cabf7da3796ae6fe19c4cb3bdd3525492988c70522628af5daa124bae2b5
  - message_count: 378
    topic_metadata:
      name: /elevation/dig
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: 
        RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  - message_count: 378
    topic_metadata:
      name: /elevation/dump
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: 
        RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  version: 9
