# live_view: the graph over the Foxglove WebSocket protocol (exact_ros.nodes.live_view); layout: params/foxglove/exact_live.json
live_view:
  ros__parameters:
    host: 127.0.0.1                   # loopback only (127.0.0.1, ::1, localhost); tunnel the port to view from elsewhere
    port: 8765
    topics:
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
      - /tf
      - /tf_static
      - /robot_description
      - /camera/front/camera_info
      - /camera/front/preprocessed
      - /diagnostics
      - /can_bridge/status
      - /exact/action_chunk
    discovery_period_s: 0.5           # [s] look for publishers of unserved topics
    resubscribe_s: 5.0                # [s] a subscription silent this long while publishers exist is made again
