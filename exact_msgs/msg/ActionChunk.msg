# A chunk of future actions predicted by the policy at one control step, for inspection and plots.
# values is row-major (chunk_length x 4): row k is the action for step t + k, columns in the
# joint order swing, boom, stick, bucket.

std_msgs/Header header   # header.stamp: the observation time the chunk was predicted from

uint8 MODE_VALVE=0       # values are valve commands [counts]
uint8 MODE_JOINT=1       # values are joint-position targets [rad]

uint8 mode               # MODE_VALVE or MODE_JOINT
uint16 chunk_length      # number of future steps in the chunk
float32 period           # [s] time between two steps of the chunk (0.1 at 10 Hz)
float32[] values         # chunk_length * 4 values: [counts] or [rad], see mode
float32[4] ensembled     # the action actually sent after temporal ensembling: [counts] or [rad]
float32 inference_time   # [s] wall time of the policy forward pass that produced the chunk
