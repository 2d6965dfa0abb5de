# Valve command for the four hydraulic functions of the excavator.
# Counts are the drive-by-wire valve set-points: NEUTRAL (8190) holds the joint still
# (zero velocity); the usable range is 0..16380 (NEUTRAL +- 8190).
# Recorded bags of this type are read and written by other tools: do not add fields.

std_msgs/Header header   # header.stamp: the time the command was issued (sample time)

uint16 NEUTRAL=8190      # [counts] zero joint velocity

uint16 swing             # [counts] swing valve
uint16 boom              # [counts] boom valve
uint16 stick             # [counts] stick (arm) valve
uint16 bucket            # [counts] bucket valve
