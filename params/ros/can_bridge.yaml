# can_bridge (src/exact_ros/exact_ros/nodes/can_bridge.py) on the excavator: socketcan, the real bus.
#   ros2 run exact_ros can_bridge --ros-args --params-file params/ros/can_bridge.yaml
# Off the machine add `-p can_interface:=virtual` (the virtual bus reaches only the same process).
# Every parameter of the node is listed here (a test checks it); units in brackets. All are read-only: set at
# launch, never at run time. The safety limits themselves are in params/can/safety_limits.yaml (commissioning);
# the values below may only NARROW them (0 / [] / -1 = the commissioned limit; a wider value fails configure).
can_bridge:
  ros__parameters:
    can_interface: socketcan          # python-can interface
    can_channel: can0                 # socketcan device, bitrate set with `ip link`
    dbc_file: ''                      # '' = params/can/exact_excavator.dbc of this checkout
    safety_limits_file: ''            # '' = params/can/safety_limits.yaml (read once at process start)
    control_rate_hz: 100.0            # [Hz] ValveCommand frames and safety ticks (DBC: every 10 ms)
    envelope_min: []                  # [counts] swing, boom, stick, bucket; [] = commissioned
    envelope_max: []                  # [counts]; [] = commissioned
    slew_rate: []                     # [counts/s]; [] = commissioned
    watchdog_timeout_s: 0.0           # [s] 0 = commissioned (0.2 s)
    max_stamp_age_s: 0.0              # [s] 0 = commissioned
    max_future_s: -1.0                # [s] -1 = commissioned
    rc_timeout_s: 0.0                 # [s] 0 = commissioned
    takeover_threshold: 0             # [counts] 0 = commissioned
    log_file: ''                      # '' = off; bags/can/bridge.log (candump) or .blf
    status_rate_hz: 10.0              # [Hz] ~/status, /diagnostics and BridgeHeartbeat frames
    auto_arm: false                   # virtual bus only: arm on activate once the RC enable is held
    autostart: true                   # main() configures and activates (false: a lifecycle manager does)
    command_topic: /excavator/valve_cmd
    rc_topic: /rc/valve_cmd
