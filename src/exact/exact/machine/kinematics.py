"""Forward and inverse kinematics of the excavator arm, vectorised over joint arrays.

Frames
    World: origin on the ground at the swing axis, x forward at swing 0, y left, z up [m].
    Cab: rotates with the upper structure, ``cab = Rz(swing) * world``; sensor mounts are given in it.
    Arm plane: the vertical plane through the swing axis at heading ``swing``; in it ``r`` is the horizontal
    distance along the heading (positive away from the machine) and ``z`` the height. The boom foot sits at
    ``(boom_foot_x, boom_foot_z)``; the arm has no lateral offset.

Joints ``q = (swing, boom, stick, bucket)`` [rad] (``exact.constants.JOINT_NAMES``); planar angles are measured
from +r towards +z (counter-clockwise in an (r, z) plot):
    swing: heading of the arm plane, about +z; positive turns left (towards +y). ``atan2(y, x)`` of the tip.
    boom: angle of the boom-foot -> stick-pin line above the horizontal; positive raises the boom.
    stick: angle of the stick (stick pin -> bucket pin) relative to the boom line, positive folds the stick
        down/in towards the machine; the stick's absolute pitch is ``boom - stick``.
    bucket: angle of the bucket (bucket pin -> tip) relative to the stick, positive curls (closes) the bucket;
        its absolute pitch is ``bucket_pitch = boom - stick - bucket``.
    All zero: boom, stick and bucket in one horizontal line, tip at
    ``(boom_foot_x + boom_length + stick_length + bucket_length, 0, boom_foot_z)``.

Bucket mouth: the outward normal of the bucket opening points at ``mouth_angle = bucket_pitch - pi/2`` in the
arm plane: +pi/2 is mouth up (carrying), 0 horizontal away from the machine, +-pi towards it (digging stroke),
-pi/2 mouth down (dumping). ``bucket_openness = -sin(mouth_angle)`` is 1 for mouth down and -1 for mouth up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exact.machine.params import ExcavatorParams, MountPose

#: Points returned by :func:`forward_kinematics`, in order.
POINT_NAMES: tuple[str, ...] = ('swing_base', 'boom_foot', 'boom_tip', 'stick_tip', 'bucket_tip')
SWING_BASE, BOOM_FOOT, BOOM_TIP, STICK_TIP, BUCKET_TIP = range(5)


class IKError(ValueError):
    """A strict inverse-kinematics request has no solution within reach and joint limits."""


def as_joints(q: np.ndarray | list | tuple, name: str = 'q') -> np.ndarray:
    """``q`` as a float64 array of shape (..., 4); raises ValueError on a wrong shape or non-finite values."""
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 4:
        raise ValueError(f'{name}: expected joint positions of shape (..., 4) (swing, boom, stick, bucket), '
                         f'got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name}: joint positions must be finite')
    return arr


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [-pi, pi) [rad]."""
    return np.mod(np.add(a, np.pi), 2.0 * np.pi) - np.pi


def planar_points(params: ExcavatorParams, boom: np.ndarray, stick: np.ndarray,
                  bucket: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(r, z) [m] of boom foot, boom tip, stick tip and bucket tip in the arm plane, each of shape (..., 4)."""
    boom = np.asarray(boom, dtype=np.float64)
    p2 = boom - stick
    p3 = p2 - bucket
    r1 = params.boom_foot_x + params.boom_length * np.cos(boom)
    z1 = params.boom_foot_z + params.boom_length * np.sin(boom)
    r2 = r1 + params.stick_length * np.cos(p2)
    z2 = z1 + params.stick_length * np.sin(p2)
    r3 = r2 + params.bucket_length * np.cos(p3)
    z3 = z2 + params.bucket_length * np.sin(p3)
    r0 = np.full_like(r1, params.boom_foot_x)
    z0 = np.full_like(z1, params.boom_foot_z)
    return np.stack([r0, r1, r2, r3], axis=-1), np.stack([z0, z1, z2, z3], axis=-1)


def forward_kinematics(params: ExcavatorParams, q: np.ndarray | list | tuple) -> np.ndarray:
    """World positions of the arm's points for joints ``q`` (..., 4) [rad].

    Returns:
        (..., 5, 3) [m]: swing_base (0, 0, 0), boom_foot, boom_tip (stick pin), stick_tip (bucket pin),
        bucket_tip (cutting edge centre); index with ``SWING_BASE`` ... ``BUCKET_TIP``.
    """
    q = as_joints(q)
    r, z = planar_points(params, q[..., 1], q[..., 2], q[..., 3])
    c = np.cos(q[..., 0])[..., None]
    s = np.sin(q[..., 0])[..., None]
    out = np.zeros(q.shape[:-1] + (5, 3))
    out[..., 1:, 0] = r * c
    out[..., 1:, 1] = r * s
    out[..., 1:, 2] = z
    return out


def bucket_tip(params: ExcavatorParams, q: np.ndarray | list | tuple) -> np.ndarray:
    """World position of the bucket tip (..., 3) [m]."""
    return forward_kinematics(params, q)[..., BUCKET_TIP, :]


def stick_pitch(q: np.ndarray | list | tuple) -> np.ndarray:
    """Absolute pitch of the stick line above the horizontal, ``boom - stick`` (...) [rad]."""
    q = as_joints(q)
    return q[..., 1] - q[..., 2]


def bucket_pitch(q: np.ndarray | list | tuple) -> np.ndarray:
    """Absolute pitch of the bucket pin -> tip line above the horizontal, ``boom - stick - bucket`` (...) [rad]."""
    q = as_joints(q)
    return q[..., 1] - q[..., 2] - q[..., 3]


def mouth_angle(q: np.ndarray | list | tuple) -> np.ndarray:
    """Direction of the bucket mouth's outward normal in the arm plane, wrapped to [-pi, pi) [rad]."""
    return wrap_angle(bucket_pitch(q) - np.pi / 2)


def bucket_openness(q: np.ndarray | list | tuple) -> np.ndarray:
    """``-sin(mouth_angle)``: 1 with the mouth straight down (dumping), -1 straight up (carrying) (...)."""
    return np.cos(bucket_pitch(q))


def within_limits(params: ExcavatorParams, q: np.ndarray | list | tuple, tol: float = 1e-9) -> np.ndarray:
    """True where every joint of ``q`` (..., 4) is inside ``[joint_min - tol, joint_max + tol]``."""
    q = as_joints(q)
    lo = np.asarray(params.joint_min) - tol
    hi = np.asarray(params.joint_max) + tol
    return np.all((q >= lo) & (q <= hi), axis=-1)


def clip_to_limits(params: ExcavatorParams, q: np.ndarray | list | tuple) -> np.ndarray:
    """``q`` (..., 4) clipped to the joint limits."""
    return np.clip(as_joints(q), params.joint_min, params.joint_max)


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (3, 3) (REP-103 fixed-axis roll, pitch, yaw)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def mount_transform(mount: MountPose, swing: float) -> np.ndarray:
    """``world_T_sensor`` (4, 4): maps sensor-frame points (x forward, y left, z up) to the world frame."""
    cs, ss = math.cos(swing), math.sin(swing)
    rz = np.array([[cs, -ss, 0.0], [ss, cs, 0.0], [0.0, 0.0, 1.0]])
    out = np.eye(4)
    out[:3, :3] = rz @ rotation_rpy(mount.roll, mount.pitch, mount.yaw)
    out[:3, 3] = rz @ np.array([mount.x, mount.y, mount.z])
    return out


@dataclass(frozen=True)
class IKResult:
    """Result of :func:`inverse_kinematics`; every array has the batch shape of the request.

    ``q`` is always within the joint limits (best effort when ``ok`` is False: clipped to the limits, with the
    bucket pin pulled onto the reachable distance).
    """

    q: np.ndarray  #: (..., 4) joint positions [rad]
    ok: np.ndarray  #: (...) bool: tip reached within the joint limits (pitch as requested unless adjusted)
    in_reach: np.ndarray  #: (...) bool: the bucket pin distance is reachable by boom and stick
    within_limits: np.ndarray  #: (...) bool: the unclipped solution respected every joint limit
    position_error: np.ndarray  #: (...) distance of FK(q)'s tip from the requested tip [m]
    pitch: np.ndarray  #: (...) bucket pitch of ``q`` [rad]
    pitch_adjusted: np.ndarray  #: (...) bool: the pitch was changed to satisfy the joint limits


def _planar_ik(params: ExcavatorParams, r: np.ndarray, z: np.ndarray,
               phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Boom, stick, bucket angles placing the tip at (r, z) with bucket pitch phi; also the in-reach mask."""
    l1, l2, l3 = params.boom_length, params.stick_length, params.bucket_length
    dx = r - l3 * np.cos(phi) - params.boom_foot_x
    dz = z - l3 * np.sin(phi) - params.boom_foot_z
    c2 = (dx * dx + dz * dz - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    in_reach = np.abs(c2) <= 1.0 + 1e-12
    th2 = np.arccos(np.clip(c2, -1.0, 1.0))
    th1 = wrap_angle(np.arctan2(dz, dx) + np.arctan2(l2 * np.sin(th2), l1 + l2 * np.cos(th2)))
    th3 = wrap_angle(th1 - th2 - phi)
    return th1, th2, th3, in_reach


def _arm_ok(params: ExcavatorParams, th1: np.ndarray, th2: np.ndarray, th3: np.ndarray, in_reach: np.ndarray,
            tol: float = 1e-9) -> np.ndarray:
    lo, hi = params.joint_min, params.joint_max
    return (in_reach & (th1 >= lo[1] - tol) & (th1 <= hi[1] + tol) & (th2 >= lo[2] - tol) & (th2 <= hi[2] + tol)
            & (th3 >= lo[3] - tol) & (th3 <= hi[3] + tol))


def _adjust_pitch(params: ExcavatorParams, r: np.ndarray, z: np.ndarray, phi: np.ndarray,
                  steps: int = 720, refine: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """Feasible pitch nearest to ``phi`` for each (r, z) (1-D arrays); returns (pitch, found)."""
    delta = np.linspace(-np.pi, np.pi, steps + 1)
    delta = delta[np.argsort(np.abs(delta), kind='stable')]  # 0, -d, +d, -2d, ... nearest first
    cand = phi[:, None] + delta[None, :]
    th1, th2, th3, reach = _planar_ik(params, r[:, None], z[:, None], cand)
    feas = _arm_ok(params, th1, th2, th3, reach)
    found = feas.any(axis=1)
    k = np.argmax(feas, axis=1)
    good = delta[k]  # feasible offset (0 where none was found)
    step = 2.0 * np.pi / steps
    bad = good - np.sign(good) * step  # neighbour towards the requested pitch: infeasible (or 0 itself)
    for _ in range(refine):  # bisection on the boundary between bad and good
        mid = 0.5 * (good + bad)
        t1, t2, t3, rc = _planar_ik(params, r, z, phi + mid)
        ok = _arm_ok(params, t1, t2, t3, rc)
        good = np.where(ok, mid, good)
        bad = np.where(ok, bad, mid)
    return np.where(found, phi + good, phi), found


def inverse_kinematics(params: ExcavatorParams, tip: np.ndarray | list | tuple, pitch: np.ndarray | float, *,
                       swing_hint: np.ndarray | float | None = None, adjust_pitch: bool = False,
                       strict: bool = False, tol: float = 1e-6) -> IKResult:
    """Joint positions placing the bucket tip at ``tip`` with bucket pitch ``pitch``.

    Args:
        tip: world position(s) of the bucket tip (..., 3) [m].
        pitch: requested bucket pitch ``boom - stick - bucket`` (...) or scalar [rad].
        swing_hint: current swing (...) [rad]; the swing ``atan2(y, x)`` is unwrapped to the nearest equivalent
            angle (no 2 pi jumps) when the limits allow, and it is used where the tip is on the swing axis.
        adjust_pitch: where the requested pitch violates a joint limit, use the nearest pitch that does not.
        strict: raise :class:`IKError` naming the first failing sample instead of returning a best effort.
        tol: position tolerance for ``ok`` [m].

    Returns:
        :class:`IKResult`; the elbow configuration is the excavator's (stick folded down, ``stick`` in [0, pi]).
        The arm plane is the one through the tip (``swing = atan2(y, x)``), so the tip is always ahead of the
        swing axis in it; a tip on the axis keeps ``swing_hint`` (or 0).
    """
    tip = np.asarray(tip, dtype=np.float64)
    if tip.ndim == 0 or tip.shape[-1] != 3 or not np.all(np.isfinite(tip)):
        raise ValueError(f'tip: expected finite positions of shape (..., 3), got shape {tip.shape}')
    batch = tip.shape[:-1]
    phi = np.broadcast_to(np.asarray(pitch, dtype=np.float64), batch).astype(np.float64).reshape(-1)
    if not np.all(np.isfinite(phi)):
        raise ValueError('pitch must be finite')
    t = tip.reshape(-1, 3)
    x, y, z = t[:, 0], t[:, 1], t[:, 2]
    rxy = np.hypot(x, y)
    raw = np.arctan2(y, x)
    lo_s, hi_s = params.joint_min[0], params.joint_max[0]
    if swing_hint is not None:
        hint = np.broadcast_to(np.asarray(swing_hint, dtype=np.float64), batch).reshape(-1)
        unwrapped = hint + wrap_angle(raw - hint)
        raw = np.where((unwrapped >= lo_s) & (unwrapped <= hi_s), unwrapped, raw)
        raw = np.where(rxy < 1e-9, hint, raw)
    swing_ok = (raw >= lo_s - 1e-12) & (raw <= hi_s + 1e-12)
    swing = np.clip(raw, lo_s, hi_s)
    r = x * np.cos(swing) + y * np.sin(swing)

    th1, th2, th3, in_reach = _planar_ik(params, r, z, phi)
    arm_ok = _arm_ok(params, th1, th2, th3, in_reach)
    adjusted = np.zeros_like(arm_ok)
    if adjust_pitch and not arm_ok.all():
        idx = np.nonzero(~arm_ok)[0]
        new_phi, found = _adjust_pitch(params, r[idx], z[idx], phi[idx])
        sel = idx[found]
        phi = phi.copy()
        phi[sel] = new_phi[found]
        a1, a2, a3, rc = _planar_ik(params, r[sel], z[sel], phi[sel])
        th1[sel], th2[sel], th3[sel], in_reach[sel] = a1, a2, a3, rc
        arm_ok[sel] = _arm_ok(params, a1, a2, a3, rc)
        adjusted[sel] = True
    lim_ok = _arm_ok(params, th1, th2, th3, np.ones_like(in_reach)) & swing_ok
    q = np.stack([swing, th1, th2, th3], axis=-1)
    q = np.clip(q, params.joint_min, params.joint_max)
    err = np.linalg.norm(bucket_tip(params, q) - t, axis=-1)
    ok = in_reach & arm_ok & swing_ok & (err <= tol)
    if strict and not ok.all():
        i = int(np.nonzero(~ok)[0][0])
        why = ('out of reach' if not in_reach[i] else 'swing outside its limits' if not swing_ok[i]
               else 'joint limits violated (boom, stick, bucket = '
                    f'{th1[i]:.3f}, {th2[i]:.3f}, {th3[i]:.3f} rad)')
        raise IKError(f'inverse_kinematics: sample {i} (tip {t[i].round(4).tolist()} m, pitch {phi[i]:.4f} rad): '
                      f'{why}; best effort leaves the tip {err[i]:.3f} m away')
    return IKResult(
        q=q.reshape(batch + (4,)), ok=ok.reshape(batch), in_reach=in_reach.reshape(batch),
        within_limits=lim_ok.reshape(batch), position_error=err.reshape(batch),
        pitch=bucket_pitch(q).reshape(batch), pitch_adjusted=adjusted.reshape(batch))
