"""The bag schema every ExACT recording and tool uses: one bag per episode, MCAP storage, rosbag2 format 9.

| topic | type | content |
|---|---|---|
| /excavator/joint_states | sensor_msgs/msg/JointState | measured joints, 10 Hz |
| /excavator/valve_cmd | exact_msgs/msg/ValveCommand | valve command sent to the machine, 10 Hz |
| /excavator/oil_temperature | sensor_msgs/msg/Temperature | hydraulic oil temperature [degC], 10 Hz (optional) |
| /excavator/joint_target | sensor_msgs/msg/JointState | joint-position command (joint-control tasks) |
| /rc/valve_cmd | exact_msgs/msg/ValveCommand | operator's remote-control command |
| /camera/front/image_raw/compressed | sensor_msgs/msg/CompressedImage | front camera, 480x640 |
| /lidar/points | sensor_msgs/msg/PointCloud2 | LiDAR scan, x y z [m] |
| /elevation/dig, /elevation/dump | sensor_msgs/msg/Image | cropped elevation maps, 480x640x3 |

Header stamps carry the sample time; the bag's receive (log) time may differ. A bag may hold a subset (bags
recorded before the oil temperature was added have none; every reader treats it as optional).
"""

from __future__ import annotations

JOINT_STATES = '/excavator/joint_states'
VALVE_CMD = '/excavator/valve_cmd'
OIL_TEMPERATURE = '/excavator/oil_temperature'
#: Soil in the bucket [m^3] (an onboard weighing system; the virtual excavator's own), std_msgs/Float64 ``data``
PAYLOAD = '/excavator/payload'
JOINT_TARGET = '/excavator/joint_target'
RC_VALVE_CMD = '/rc/valve_cmd'
CAMERA_FRONT = '/camera/front/image_raw/compressed'
LIDAR_POINTS = '/lidar/points'
ELEVATION_DIG = '/elevation/dig'
ELEVATION_DUMP = '/elevation/dump'

JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
VALVE_COMMAND_TYPE = 'exact_msgs/msg/ValveCommand'
COMPRESSED_IMAGE_TYPE = 'sensor_msgs/msg/CompressedImage'
IMAGE_TYPE = 'sensor_msgs/msg/Image'
POINT_CLOUD_TYPE = 'sensor_msgs/msg/PointCloud2'
TEMPERATURE_TYPE = 'sensor_msgs/msg/Temperature'
FLOAT64_TYPE = 'std_msgs/msg/Float64'
ACTION_CHUNK_TYPE = 'exact_msgs/msg/ActionChunk'
BRIDGE_STATUS_TYPE = 'exact_msgs/msg/BridgeStatus'

#: topic -> message type of the schema
TOPICS: dict[str, str] = {
    JOINT_STATES: JOINT_STATE_TYPE,
    VALVE_CMD: VALVE_COMMAND_TYPE,
    OIL_TEMPERATURE: TEMPERATURE_TYPE,
    PAYLOAD: FLOAT64_TYPE,
    JOINT_TARGET: JOINT_STATE_TYPE,
    RC_VALVE_CMD: VALVE_COMMAND_TYPE,
    CAMERA_FRONT: COMPRESSED_IMAGE_TYPE,
    LIDAR_POINTS: POINT_CLOUD_TYPE,
    ELEVATION_DIG: IMAGE_TYPE,
    ELEVATION_DUMP: IMAGE_TYPE,
}

#: Image streams of the policy by short name -> topic
IMAGE_TOPICS: dict[str, str] = {
    'camera': CAMERA_FRONT,
    'dig': ELEVATION_DIG,
    'dump': ELEVATION_DUMP,
}

#: Frame ids written by ExACT's tools
FRAME_BASE = 'base_link'
FRAME_CAMERA = 'camera_front'
FRAME_LIDAR = 'lidar'
FRAME_MAP = 'map'

# Frames and camera model beside the schema topics (recorded by ``recorder``; see exact.machine.frames)
TF = '/tf'
TF_STATIC = '/tf_static'
TF_MESSAGE_TYPE = 'tf2_msgs/msg/TFMessage'
CAMERA_INFO = '/camera/front/camera_info'
CAMERA_INFO_TYPE = 'sensor_msgs/msg/CameraInfo'
#: topic -> type of the frame topics a recording carries besides TOPICS
TF_TOPICS: dict[str, str] = {TF: TF_MESSAGE_TYPE, TF_STATIC: TF_MESSAGE_TYPE}
