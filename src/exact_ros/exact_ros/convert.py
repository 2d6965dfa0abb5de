"""Message <-> numpy conversion at the ROS edge (the core never sees message classes)."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

from exact.constants import JOINT_NAMES
from exact_msgs.msg import BridgeStatus, ValveCommand


def to_time(t: float) -> Time:
    """builtin_interfaces/Time from seconds."""
    sec = int(np.floor(t))
    return Time(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def from_time(stamp: Time) -> float:
    """Seconds from builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def valve_msg(values, t: float, frame_id: str = 'base_link') -> ValveCommand:
    """ValveCommand from (4,) counts (rounded; must lie in uint16)."""
    v = np.rint(np.asarray(values, dtype=np.float64).reshape(4))
    if not np.all(np.isfinite(v)) or v.min() < 0 or v.max() > 65535:
        raise ValueError(f'valve values {values!r} are not uint16 counts')
    msg = ValveCommand()
    msg.header.stamp = to_time(t)
    msg.header.frame_id = frame_id
    msg.swing, msg.boom, msg.stick, msg.bucket = (int(x) for x in v)
    return msg


def valve_values(msg: ValveCommand) -> np.ndarray:
    """(4,) float64 counts of a ValveCommand, joint order."""
    return np.array([msg.swing, msg.boom, msg.stick, msg.bucket], dtype=np.float64)


def joint_state_msg(positions, t: float, velocities=None, frame_id: str = 'base_link') -> JointState:
    """JointState named swing, boom, stick, bucket; positions [rad], velocities [rad/s]."""
    msg = JointState()
    msg.header.stamp = to_time(t)
    msg.header.frame_id = frame_id
    msg.name = list(JOINT_NAMES)
    msg.position = [float(x) for x in np.asarray(positions).reshape(4)]
    if velocities is not None:
        msg.velocity = [float(x) for x in np.asarray(velocities).reshape(4)]
    return msg


def joint_positions(msg: JointState) -> np.ndarray:
    """(4,) positions [rad] of a JointState in joint order (reordered by name; ValueError naming the joints)."""
    names = list(msg.name)
    if len(msg.position) != len(names):
        raise ValueError(f'JointState: {len(msg.position)} positions for {len(names)} names {names}')
    if names == list(JOINT_NAMES):
        return np.asarray(msg.position, dtype=np.float64)
    missing = [n for n in JOINT_NAMES if n not in names]
    if missing:
        raise ValueError(f'JointState names {names} lack {missing}')
    return np.array([msg.position[names.index(n)] for n in JOINT_NAMES], dtype=np.float64)


def bridge_status_msg(data, t: float) -> BridgeStatus:
    """BridgeStatus from an ``exact.bridge.BridgeStatusData`` (same field names), stamped ``t`` [s]."""
    msg = BridgeStatus()
    msg.header.stamp = to_time(t)
    msg.state = int(data.state)
    msg.detail = str(data.detail)
    msg.last_command_age = float(data.last_command_age)
    msg.last_sent = [int(v) for v in data.last_sent]
    for name in ('frames_sent', 'commands_received', 'commands_clamped', 'commands_rejected', 'watchdog_trips',
                 'rc_frames_decoded', 'takeovers', 'consent_losses', 'arms_refused', 'send_errors', 'receive_errors',
                 'foreign_valve_frames'):
        setattr(msg, name, int(getattr(data, name)))
    if data.rc is not None:
        msg.rc_state, msg.rc_enable, msg.rc_age = int(data.rc.state), bool(data.rc.enable), float(data.rc.age_s)
    else:
        msg.rc_age = -1.0
    msg.source = str(data.source)
    msg.reject_reasons = [str(k) for k in data.rejected_by_reason]
    msg.reject_counts = [int(v) for v in data.rejected_by_reason.values()]
    msg.frame_reject_reasons = [str(k) for k in data.frames_rejected]
    msg.frame_reject_counts = [int(v) for v in data.frames_rejected.values()]
    return msg


def bridge_diagnostics(data, status: BridgeStatus, extra: dict, name: str):
    """/diagnostics (DiagnosticArray) of the bridge: level by state, every counter as a key/value."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from exact.bridge import STATE_NAMES

    state = int(data.state)
    rc_lost = data.rc is None or data.rc.state == 0
    if state in (BridgeStatus.STATE_FAULT, BridgeStatus.STATE_ESTOP):
        level = DiagnosticStatus.ERROR
    elif state in (BridgeStatus.STATE_WATCHDOG_NEUTRAL, BridgeStatus.STATE_OPERATOR) or rc_lost:
        level = DiagnosticStatus.WARN
    else:
        level = DiagnosticStatus.OK
    kv = {'state': STATE_NAMES.get(state, str(state)), 'rc': 'LOST' if rc_lost else 'FRESH',
          'rc_enable': str(bool(data.rc and data.rc.enable)), 'source': data.source or '(none)',
          'last_error': data.last_error or '(none)', 'last_sent': str(list(data.last_sent))}
    for field in ('frames_sent', 'commands_received', 'commands_clamped', 'commands_rejected', 'watchdog_trips',
                  'rc_frames_decoded', 'takeovers', 'consent_losses', 'arms_refused', 'send_errors', 'receive_errors',
                  'foreign_valve_frames'):
        kv[field] = str(getattr(data, field))
    kv.update({f'rejected_{k}': str(v) for k, v in data.rejected_by_reason.items()})
    kv.update({f'frames_rejected_{k}': str(v) for k, v in data.frames_rejected.items()})
    kv.update({f'rx_{k}': str(v) for k, v in extra.items()})
    st = DiagnosticStatus(level=level, name=f'{name.lstrip("/")}: valve path', hardware_id='can',
                          message=data.detail, values=[KeyValue(key=k, value=v) for k, v in kv.items()])
    msg = DiagnosticArray(status=[st])
    msg.header.stamp = status.header.stamp
    return msg


# ---------------------------------------------------------------------------------------------------------------
# images and point clouds (sim_excavator, elevation_map_cropper, camera_preprocessor)
# Appended section: its imports are here so the functions above stay untouched.
import importlib  # noqa: E402

import cv2  # noqa: E402
from sensor_msgs.msg import CompressedImage, Image, PointCloud2, PointField  # noqa: E402

from exact.data.bagio import decode_image, decode_point_cloud  # noqa: E402


def image_msg(rgb, t: float, frame_id: str = 'map') -> Image:
    """sensor_msgs/Image (rgb8) from an RGB uint8 (H, W, 3) array, stamped ``t`` [s]."""
    a = np.asarray(rgb)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f'expected an RGB uint8 (H, W, 3) image, got {a.dtype} {a.shape}')
    msg = Image()
    msg.header.stamp = to_time(t)
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(a.shape[0]), int(a.shape[1])
    msg.encoding = 'rgb8'
    msg.is_bigendian = 0
    msg.step = 3 * msg.width
    msg.data = np.ascontiguousarray(a).tobytes()
    return msg


def compressed_image_msg(rgb, t: float, fmt: str = 'jpeg', quality: int = 90,
                         frame_id: str = 'camera_front') -> CompressedImage:
    """sensor_msgs/CompressedImage ('jpeg' or 'png') from an RGB uint8 (H, W, 3) array, stamped ``t`` [s]."""
    a = np.asarray(rgb)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f'expected an RGB uint8 (H, W, 3) image, got {a.dtype} {a.shape}')
    if fmt not in ('jpeg', 'png'):
        raise ValueError(f"image format must be 'jpeg' or 'png', got {fmt!r}")
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if fmt == 'jpeg' else []
    ok, buf = cv2.imencode('.jpg' if fmt == 'jpeg' else '.png', cv2.cvtColor(a, cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise ValueError(f'cannot encode a {a.shape} image as {fmt}')
    msg = CompressedImage()
    msg.header.stamp = to_time(t)
    msg.header.frame_id = frame_id
    msg.format = fmt
    msg.data = buf.tobytes()
    return msg


def image_array(msg: Image | CompressedImage) -> np.ndarray:
    """RGB uint8 (H, W, 3) of a sensor_msgs Image (rgb8, bgr8, mono8) or CompressedImage (ValueError if not)."""
    return decode_image(msg)


def point_cloud_msg(points, t: float, frame_id: str = 'lidar') -> PointCloud2:
    """sensor_msgs/PointCloud2 with float32 fields x, y, z [m] from an (N, 3) array, stamped ``t`` [s]."""
    p = np.ascontiguousarray(np.asarray(points, dtype='<f4').reshape(-1, 3))
    msg = PointCloud2()
    msg.header.stamp = to_time(t)
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, int(len(p))
    msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate('xyz')]
    msg.is_bigendian = False
    msg.point_step, msg.row_step = 12, 12 * int(len(p))
    msg.data = p.tobytes()
    msg.is_dense = bool(np.isfinite(p).all())
    return msg


def point_cloud_array(msg: PointCloud2) -> np.ndarray:
    """(N, 3) float32 x, y, z [m] of a PointCloud2 with FLOAT32 x, y, z fields (ValueError if not)."""
    return decode_point_cloud(msg)


def joint_velocities(msg: JointState) -> np.ndarray | None:
    """(4,) velocities [rad/s] of a JointState in joint order, or None if it carries none."""
    names = list(msg.name)
    if len(msg.velocity) != len(names):
        return None
    if names == list(JOINT_NAMES):
        return np.asarray(msg.velocity, dtype=np.float64)
    joint_positions(msg)  # the same name checks
    return np.array([msg.velocity[names.index(n)] for n in JOINT_NAMES], dtype=np.float64)


def stamp_seconds(msg) -> float:
    """Header stamp [s] of a message with a std_msgs/Header."""
    return from_time(msg.header.stamp)


def message_class(msgtype: str) -> type:
    """The rclpy message class of a type name 'pkg/msg/Type' (ValueError naming it if not installed)."""
    pkg, sep, name = msgtype.partition('/msg/')
    if not sep or not pkg or not name or '/' in name:
        raise ValueError(f'message type {msgtype!r} is not of the form pkg/msg/Type')
    try:
        cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f'message type {msgtype!r} is not installed: {exc}') from exc
    return cls


def serving_qos(infos, depth: int):
    """A subscription QoS every publisher of ``infos`` (``get_publishers_info_by_topic``) can serve: best effort if
    any publisher is, transient local only if all are -> (profile, reliable)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
    return qos, reliable
