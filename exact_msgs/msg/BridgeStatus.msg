# State of the CAN valve bridge, published periodically by can_bridge.

std_msgs/Header header          # header.stamp: when this status was taken

uint8 STATE_DISARMED=0          # output held at neutral, commands ignored
uint8 STATE_ARMED=1             # commands pass through the safety envelope to the bus
uint8 STATE_WATCHDOG_NEUTRAL=2  # armed, but the last valid command is too old: neutral is sent
uint8 STATE_ESTOP=3             # latched emergency stop: neutral until an explicit reset
uint8 STATE_FAULT=4             # bus or configuration fault: neutral, see detail

uint8 state                     # one of STATE_*
string detail                   # human-readable reason for the state (empty when none)

float32 last_command_age        # [s] age of the last valid command (-1 when none received yet)
uint16[4] last_sent             # [counts] last valve values written to the bus: swing, boom, stick, bucket
uint64 frames_sent              # CAN command frames written since configure
uint64 commands_received        # ValveCommand messages received
uint64 commands_clamped         # commands changed by the envelope or the slew limit
uint64 commands_rejected        # commands refused (NaN, out of range, stale stamp, not armed)
uint64 watchdog_trips           # times the watchdog switched to neutral
uint64 rc_frames_decoded        # remote-control frames decoded and republished on /rc/valve_cmd
