# camera_preprocessor (src/exact_ros/exact_ros/nodes/camera_preprocessor.py): camera -> policy-sized RGB image.
#   ros2 run exact_ros camera_preprocessor --ros-args --params-file params/ros/camera_preprocessor.yaml
# Output is rgb8 uint8; the policy runner scales and normalises (mean/std) internally.
# Every parameter of the node is listed here (a test checks it); all are read-only; units in brackets.
camera_preprocessor:
  ros__parameters:
    input_topic: /camera/front/image_raw/compressed
    input_type: auto                  # auto (compressed if the topic ends in /compressed) | compressed | raw
    output_topic: /camera/front/preprocessed
    height: 480                       # [px] the policy config's image_height (params/policy/*.yaml)
    width: 640                        # [px] image_width
    sensor_qos: best_effort           # best_effort (qos_profile_sensor_data) | reliable
    input_info_topic: /camera/front/camera_info  # the input camera's CameraInfo ('' = the sensors.yaml camera model)
    output_info_topic: /camera/front/preprocessed/camera_info  # CameraInfo of the output images
