# can_bridge (src/exact_ros/exact_ros/nodes/can_bridge.py) on the excavator: socketcan, the real bus.
#   ros2 run exact_ros can_bridge --ros-args --params-file params/ros/can_bridge.yaml
# Off the machine add `-p can_interface:=virtual` (the virtual bus reaches only the same process).
# Every parameter of the node is listed here (a test checks it); units in brackets.
can_bridge:
  ros__parameters:
    can_interface: socketcan          # python-can interface (read-only)
    can_channel: can0                 # socketcan device, bitrate set with `ip link` (read-only)
    dbc_file: ''                      # '' = params/can/exact_excavator.dbc of this checkout (read-only)
    control_rate_hz: 100.0            # [Hz] ValveCommand frames and safety ticks (DBC: every 10 ms)
    envelope_min: [2190, 2190, 2190, 2190]      # [counts] swing, boom, stick, bucket; each <= 8190
    envelope_max: [14190, 14190, 14190, 14190]  # [counts] each >= 8190
    slew_rate: [20000.0, 20000.0, 20000.0, 20000.0]  # [counts/s] growth of |cmd - 8190|; 200 counts per tick
    watchdog_timeout_s: 0.2           # [s] no accepted command for this long -> neutral
    max_stamp_age_s: 0.2              # [s] commands stamped longer ago at receipt are refused
    max_future_s: 0.05                # [s] commands stamped further ahead are refused
    log_file: ''                      # '' = off; bags/can/bridge.log (candump) or .blf
    status_rate_hz: 10.0              # [Hz] ~/status and BridgeHeartbeat frames
    auto_arm: false                   # never on the machine: arm with the ~/arm service
    autostart: true                   # main() configures and activates (false: a lifecycle manager does)
    command_topic: /excavator/valve_cmd
    rc_topic: /rc/valve_cmd
