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
                 'rc_frames_decoded'):
        setattr(msg, name, int(getattr(data, name)))
    return msg
