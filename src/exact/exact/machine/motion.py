"""Simple speed-limited joint paths for scripts and tests (not an operator: no dynamics, no valves)."""

from __future__ import annotations

import math

import numpy as np

from exact.machine.kinematics import as_joints, bucket_tip, inverse_kinematics
from exact.machine.params import ExcavatorParams


def joint_path(params: ExcavatorParams, q0: np.ndarray, q1: np.ndarray, dt: float,
               speed_scale: float = 1.0) -> np.ndarray:
    """Joint positions (n, 4) [rad] from ``q0`` (excluded) to ``q1`` (included) in steps of ``dt`` [s], linear in
    joint space, with every joint within ``speed_scale * max_speed``."""
    q0, q1 = as_joints(q0, 'q0'), as_joints(q1, 'q1')
    if not (dt > 0 and speed_scale > 0):
        raise ValueError('dt and speed_scale must be > 0')
    vmax = np.asarray(params.max_speed) * speed_scale
    n = max(1, int(math.ceil(float(np.max(np.abs(q1 - q0) / (vmax * dt))) - 1e-9)))
    s = (np.arange(1, n + 1) / n)[:, None]
    return q0[None, :] + (q1 - q0)[None, :] * s


def tip_line_path(params: ExcavatorParams, q0: np.ndarray, tip_end: np.ndarray, pitch_end: float, dt: float,
                  tip_speed: float = 0.5, speed_scale: float = 1.0) -> np.ndarray:
    """Joint positions (n, 4) moving the bucket tip along a straight line from its position at ``q0`` to
    ``tip_end`` (3,) [m] at ``tip_speed`` [m/s], the bucket pitch going linearly to ``pitch_end`` [rad].

    Each waypoint is solved by IK (pitch adjusted to the joint limits where needed) and reached within the joint
    speed limits, so the path may take longer than ``length / tip_speed``.
    """
    q0 = as_joints(q0, 'q0')
    start = bucket_tip(params, q0)
    pitch0 = float(q0[1] - q0[2] - q0[3])
    end = np.asarray(tip_end, dtype=np.float64)
    n = max(1, int(math.ceil(float(np.linalg.norm(end - start)) / (tip_speed * dt))))
    s = (np.arange(1, n + 1) / n)[:, None]
    tips = start[None, :] + (end - start)[None, :] * s
    pitches = pitch0 + (pitch_end - pitch0) * s[:, 0]
    out = []
    q = q0
    for tip, pitch in zip(tips, pitches):
        target = inverse_kinematics(params, tip, pitch, swing_hint=q[0], adjust_pitch=True).q
        seg = joint_path(params, q, target, dt, speed_scale)
        out.append(seg)
        q = seg[-1]
    return np.concatenate(out)


def tip_path_to(params: ExcavatorParams, q0: np.ndarray, tip: np.ndarray, pitch: float, dt: float,
                speed_scale: float = 1.0) -> np.ndarray:
    """Joint-space path (n, 4) from ``q0`` to the IK solution for ``tip`` (3,) [m] and ``pitch`` [rad]."""
    q0 = as_joints(q0, 'q0')
    target = inverse_kinematics(params, tip, pitch, swing_hint=q0[0], adjust_pitch=True).q
    return joint_path(params, q0, target, dt, speed_scale)
