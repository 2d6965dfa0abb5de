"""ExACT core: the machine (excavator parameters and arm kinematics).

``ExcavatorParams`` (frozen, ``params/machine/excavator_21t.yaml``) and vectorised forward/inverse kinematics;
frames and angle conventions are documented in :mod:`exact.machine.kinematics`.
"""

from exact.machine.kinematics import (
    BOOM_FOOT,
    BOOM_TIP,
    BUCKET_TIP,
    POINT_NAMES,
    STICK_TIP,
    SWING_BASE,
    IKError,
    IKResult,
    as_joints,
    bucket_openness,
    bucket_pitch,
    bucket_tip,
    clip_to_limits,
    forward_kinematics,
    inverse_kinematics,
    mount_transform,
    mouth_angle,
    planar_points,
    rotation_rpy,
    stick_pitch,
    within_limits,
    wrap_angle,
)
from exact.machine.params import DEFAULT_EXCAVATOR_FILE, ExcavatorParams, MountPose, load_excavator, params_dir

__all__ = [
    'BOOM_FOOT', 'BOOM_TIP', 'BUCKET_TIP', 'DEFAULT_EXCAVATOR_FILE', 'POINT_NAMES', 'STICK_TIP', 'SWING_BASE',
    'ExcavatorParams', 'IKError', 'IKResult', 'MountPose', 'as_joints', 'bucket_openness', 'bucket_pitch',
    'bucket_tip', 'clip_to_limits', 'forward_kinematics', 'inverse_kinematics', 'load_excavator', 'mount_transform',
    'mouth_angle', 'params_dir', 'planar_points', 'rotation_rpy', 'stick_pitch', 'within_limits', 'wrap_angle',
]
