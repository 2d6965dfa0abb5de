# state_publisher: URDF, /tf_static and /tf of the joints from /excavator/joint_states (exact_ros.nodes.state_publisher)
state_publisher:
  ros__parameters:
    machine_file: ''                  # '' = params/machine/excavator_21t.yaml
