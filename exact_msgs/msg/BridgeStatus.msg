# State of the CAN valve bridge, published periodically by can_bridge.

std_msgs/Header header          # header.stamp: when this status was taken

uint8 STATE_DISARMED=0          # output held at neutral, commands ignored
uint8 STATE_ARMED=1             # commands pass through the safety envelope to the bus
uint8 STATE_WATCHDOG_NEUTRAL=2  # armed, but the last valid command is too old: neutral is sent
uint8 STATE_ESTOP=3             # latched emergency stop: neutral until an explicit reset
uint8 STATE_FAULT=4             # bus or configuration fault: neutral, see detail
uint8 STATE_OPERATOR=5          # the operator took over (RC lever moved): the RC command is forwarded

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

uint8 RC_LOST=0                 # no fresh RcCommand + RcStatus frames (= autonomy enable released)
uint8 RC_FRESH=1

uint8 rc_state                  # one of RC_*
bool rc_enable                  # autonomy enable (dead-man) held on the remote control
float32 rc_age                  # [s] age of the older RC frame (-1 when none yet)
uint64 takeovers                # operator takeovers (RC lever past the threshold while armed)
uint64 consent_losses           # armed, then the enable released or the RC lost
uint64 arms_refused             # arm requests refused (no consent, estop, fault)
uint64 send_errors              # frames the bus driver refused (any exception: FAULT)
uint64 receive_errors           # errors while receiving or decoding (FAULT)
uint64 foreign_valve_frames     # ValveCommand frames with our id from another sender on the bus
string source                   # the locked command source (publisher GID), empty when none
string[] reject_reasons         # commands refused, by reason (exact.bridge.safety.REJECT_REASONS) ...
uint64[] reject_counts          # ... and how many
string[] frame_reject_reasons   # received frames refused, by reason (exact.bridge.codec.REJECT_REASONS) ...
uint64[] frame_reject_counts    # ... and how many
