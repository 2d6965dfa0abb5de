# The reach task closed loop against the simulated excavator, over DDS and CAN (python-can virtual bus).
#   machine: sim_excavator (realistic plant, rendered camera) + can_bridge in one process (the virtual bus links
#            threads of one process only); the simulator's RC presses the autonomy enable once the bridge is
#            ready (rc_mode: on_ready) - the bridge arms through that consent - and the simulator reads the valve
#            frames the bridge sends.
#   camera:  camera_preprocessor, CompressedImage -> Image at the policy's resolution.
#   policy:  act_policy (checkpoint given by the caller), ValveCommand -> /excavator/valve_cmd -> can_bridge.
# The one definition of this graph: brought up by `python -m exact_ros.demo` (exact_ros.bringup) and, with ROS 2
# launch, by `ros2 launch exact_ros reach_sim.launch.py checkpoint:=...` (which reads this file).
# params: relative paths are in the params/ folder (the checkout's, or share/exact_ros/params of an install).
processes:
  - name: machine
    nodes: [exact_ros.nodes.sim_excavator:SimExcavator, exact_ros.nodes.can_bridge:CanBridge]
    params: [ros/sim_excavator.yaml, ros/can_bridge.yaml]
    args:
      sim_excavator: {valve_model: realistic, command_source: can, can_channel: exact_demo, sensors: render,
                      resolution: [96, 128], lidar_every: 0, publish_elevation: false,
                      rc_mode: on_ready}
      can_bridge: {can_interface: virtual, can_channel: exact_demo}
  - name: camera
    executable: camera_preprocessor
    params: [ros/camera_preprocessor.yaml]
    args: {height: 96, width: 128}
  - name: policy
    executable: act_policy
    params: [ros/act_policy.yaml]
    args: {trigger: joints}           # one step per joint state: ~15 ms instead of waiting for a 10 Hz tick
