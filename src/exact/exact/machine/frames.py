"""The excavator's frame tree (links, joints, sensor mounts), its transforms at a joint state, a transform buffer.

One place for the tree: the URDF (:mod:`exact.machine.urdf`), the TF publishers (``state_publisher``,
``sim_excavator``) and the cropper's lookups all come from :func:`frame_tree`. Frames (REP-103: x forward, y left,
z up; REP-105 names where they exist):

    map                  the site (world frame of :mod:`exact.machine.kinematics`); map -> base_link is static
                         (the machine stands at the site origin: identity)
    base_link            undercarriage: ground at the swing axis
    upper_structure      swing joint (about +z): the cab frame of the sensor mounts
    boom, stick, bucket  boom / stick / bucket joints at the pins; each link's x runs along its pin -> pin line,
                         its z is the arm plane's upward side at zero angles
    bucket_tip           fixed: the cutting edge centre
    camera_front         fixed: the front camera body (x optical axis, y left, z up; ``camera_mount``)
    camera_front_optical fixed: the same camera in the optical convention (x right, y down, z forward) of CameraInfo
    lidar                fixed: the LiDAR (``lidar_mount``)

Joint axes follow the angle conventions of :mod:`exact.machine.kinematics`: boom about -y (positive raises),
stick and bucket about +y (positive folds in / curls). A transform is ``parent_T_child`` (4, 4): it maps points of
the child frame into the parent frame.

:class:`TransformBuffer` composes the transforms of a tree at a stamp (static ones and time-stamped dynamic ones,
interpolated: translation linearly, rotation by slerp), the part of ``tf2_ros.Buffer`` ExACT needs: PyPI has no
tf2_ros wheel.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from exact.constants import JOINT_NAMES
from exact.data.schema import FRAME_BASE, FRAME_CAMERA, FRAME_LIDAR, FRAME_MAP
from exact.machine.kinematics import rotation_rpy
from exact.machine.params import ExcavatorParams, MountPose

FRAME_UPPER = 'upper_structure'
FRAME_BUCKET_TIP = 'bucket_tip'
FRAME_CAMERA_OPTICAL = 'camera_front_optical'
#: optical frame in the body frame: x right = -y body, y down = -z body, z forward = x body
OPTICAL_RPY = (-math.pi / 2, 0.0, -math.pi / 2)


@dataclass(frozen=True)
class Box:
    """A box visual of a link: ``size`` (x, y, z) [m] centred at ``xyz`` in the link frame."""

    size: tuple[float, float, float]
    xyz: tuple[float, float, float]
    color: tuple[float, float, float, float] = (0.95, 0.75, 0.1, 1.0)


@dataclass(frozen=True)
class Link:
    name: str
    visual: Box | None = None


@dataclass(frozen=True)
class Joint:
    """A joint of the tree: ``parent_T_child = T(xyz, rpy) @ R(axis, q)`` (``q`` = 0 for fixed joints).

    ``kind`` is 'revolute', 'continuous' or 'fixed'; moving joints carry limits [rad], a speed limit [rad/s] and
    the name of their joint state (one of ``exact.constants.JOINT_NAMES``).
    """

    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None

    def transform(self, q: float = 0.0) -> np.ndarray:
        """``parent_T_child`` (4, 4) at joint position ``q`` [rad]."""
        out = pose_matrix(self.xyz, self.rpy)
        if self.kind != 'fixed':
            out[:3, :3] = out[:3, :3] @ axis_rotation(self.axis, q)
        return out


@dataclass(frozen=True)
class FrameTree:
    """Links and joints of the machine (the URDF's content) and the static ``map -> base_link`` joint."""

    name: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    world: Joint

    @property
    def moving(self) -> tuple[Joint, ...]:
        """The joints with a joint state, in ``JOINT_NAMES`` order."""
        return tuple(j for j in self.joints if j.kind != 'fixed')

    def static_transforms(self) -> list[tuple[str, str, np.ndarray]]:
        """(parent, child, parent_T_child) of every fixed joint, ``map -> base_link`` first (/tf_static)."""
        return [(j.parent, j.child, j.transform()) for j in (self.world, *self.joints) if j.kind == 'fixed']

    def joint_transforms(self, q) -> list[tuple[str, str, np.ndarray]]:
        """(parent, child, parent_T_child) of the four moving joints at ``q`` (swing, boom, stick, bucket) (/tf)."""
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape != (len(JOINT_NAMES),) or not np.all(np.isfinite(q)):
            raise ValueError(f'joint positions must be {len(JOINT_NAMES)} finite values {JOINT_NAMES}, got {q}')
        return [(j.parent, j.child, j.transform(float(v))) for j, v in zip(self.moving, q)]


def pose_matrix(xyz, rpy) -> np.ndarray:
    """(4, 4) of a translation ``xyz`` [m] and fixed-axis roll, pitch, yaw ``rpy`` [rad] (URDF origin)."""
    out = np.eye(4)
    out[:3, :3] = rotation_rpy(*(float(v) for v in rpy))
    out[:3, 3] = [float(v) for v in xyz]
    return out


def axis_rotation(axis, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about the unit vector ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def _mount_joint(name: str, child: str, mount: MountPose) -> Joint:
    return Joint(name, 'fixed', FRAME_UPPER, child, (mount.x, mount.y, mount.z), (mount.roll, mount.pitch, mount.yaw))


def _limits(params: ExcavatorParams, i: int) -> dict:
    lo, hi = params.joint_min[i], params.joint_max[i]
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return {'kind': 'continuous', 'velocity': params.max_speed[i]}
    return {'kind': 'revolute', 'lower': lo, 'upper': hi, 'velocity': params.max_speed[i]}


def frame_tree(params: ExcavatorParams) -> FrameTree:
    """The frame tree of ``params`` (geometry from ``excavator_21t.yaml``; visuals are boxes of its sections)."""
    p = params
    swing, boom, stick, bucket = JOINT_NAMES
    bw, bh = p.boom_section
    sw, sh = p.stick_section
    depth = max(b for _, b in p.bucket_profile)  # bucket's depth from the pin -> tip line towards its back [m]
    links = (
        Link(FRAME_BASE, Box((4.6, 2.5, 1.0), (0.0, 0.0, 0.5), (0.25, 0.25, 0.25, 1.0))),  # tracks
        Link(FRAME_UPPER, Box((3.4, 2.5, 1.3), (-1.0, 0.0, 1.65))),  # house; the cab carries the sensors
        Link(boom, Box((p.boom_length, bw, bh), (0.5 * p.boom_length, 0.0, 0.0))),
        Link(stick, Box((p.stick_length, sw, sh), (0.5 * p.stick_length, 0.0, 0.0))),
        Link(bucket, Box((p.bucket_length, p.bucket_width, depth), (0.5 * p.bucket_length, 0.0, 0.5 * depth),
                         (0.3, 0.3, 0.3, 1.0))),
        Link(FRAME_BUCKET_TIP), Link(FRAME_CAMERA), Link(FRAME_CAMERA_OPTICAL), Link(FRAME_LIDAR),
    )
    joints = (
        Joint(swing, parent=FRAME_BASE, child=FRAME_UPPER, axis=(0.0, 0.0, 1.0), **_limits(p, 0)),
        Joint(boom, parent=FRAME_UPPER, child=boom, xyz=(p.boom_foot_x, 0.0, p.boom_foot_z), axis=(0.0, -1.0, 0.0),
              **_limits(p, 1)),
        Joint(stick, parent=boom, child=stick, xyz=(p.boom_length, 0.0, 0.0), axis=(0.0, 1.0, 0.0), **_limits(p, 2)),
        Joint(bucket, parent=stick, child=bucket, xyz=(p.stick_length, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
              **_limits(p, 3)),
        Joint('bucket_tip_joint', 'fixed', bucket, FRAME_BUCKET_TIP, (p.bucket_length, 0.0, 0.0)),
        _mount_joint('camera_front_joint', FRAME_CAMERA, p.camera_mount),
        Joint('camera_front_optical_joint', 'fixed', FRAME_CAMERA, FRAME_CAMERA_OPTICAL, rpy=OPTICAL_RPY),
        _mount_joint('lidar_joint', FRAME_LIDAR, p.lidar_mount),
    )
    return FrameTree(p.name, links, joints, Joint('map_joint', 'fixed', FRAME_MAP, FRAME_BASE))


# ------------------------------------------------------------------------------------------------- quaternions
def quaternion_from_matrix(m: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of the rotation part of ``m`` (3, 3) or (4, 4)."""
    r = np.asarray(m, dtype=np.float64)[:3, :3]
    t = np.trace(r)
    if t > 0.0:
        s = 2.0 * math.sqrt(t + 1.0)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0, 0.0, 0.0, (r[k, j] - r[j, k]) / s]
        q[i], q[j], q[k] = 0.25 * s, (r[j, i] + r[i, j]) / s, (r[k, i] + r[i, k]) / s
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def matrix_from_quaternion(q, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(4, 4) of the quaternion ``q`` (x, y, z, w; normalised here) and translation ``t`` [m]."""
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    out = np.eye(4)
    out[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                   [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                   [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    out[:3, 3] = t
    return out


def slerp(q0: np.ndarray, q1: np.ndarray, w: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions, ``w`` in [0, 1] from ``q0`` to ``q1``."""
    d = float(np.dot(q0, q1))
    if d < 0.0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + w * (q1 - q0)
        return q / np.linalg.norm(q)
    a = math.acos(d)
    return (math.sin((1 - w) * a) * q0 + math.sin(w * a) * q1) / math.sin(a)


# ------------------------------------------------------------------------------------------------- the buffer
class FramesNotConnected(LookupError):
    """No chain of transforms joins the two frames (yet)."""


class ExtrapolationError(LookupError):
    """The stamp lies outside a dynamic transform's samples; ``future`` when newer than the last one."""

    def __init__(self, message: str, future: bool) -> None:
        super().__init__(message)
        self.future = future


class TransformBuffer:
    """Static and time-stamped transforms of a tree; :meth:`lookup` composes them at a stamp.

    Args:
        cache_s: dynamic samples older than this behind the newest of their edge are forgotten [s].
        max_gap_s: a stamp between two samples further apart than this is not interpolated [s].
    """

    _SAME_S = 1e-6

    def __init__(self, cache_s: float = 10.0, max_gap_s: float = 0.25) -> None:
        if not (cache_s > 0 and max_gap_s > 0):
            raise ValueError(f'cache_s and max_gap_s must be > 0 [s], got {cache_s}, {max_gap_s}')
        self.cache_s, self.max_gap_s = float(cache_s), float(max_gap_s)
        self._parent: dict[str, str] = {}
        self._static: dict[str, np.ndarray] = {}
        self._stamps: dict[str, list[float]] = {}
        self._samples: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}  # child -> [(quaternion, translation)]

    @property
    def frames(self) -> set[str]:
        return set(self._parent) | set(self._parent.values())

    def set_transform(self, parent: str, child: str, transform: np.ndarray, stamp: float | None = None) -> None:
        """Add ``parent_T_child`` (4, 4); ``stamp`` [s] None for a static transform. ValueError on bad input."""
        m = np.asarray(transform, dtype=np.float64)
        if not parent or not child or parent == child:
            raise ValueError(f'a transform needs two distinct frame ids, got {parent!r} -> {child!r}')
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise ValueError(f'transform {parent} -> {child}: expected a finite (4, 4) matrix, got shape {m.shape}')
        if self._parent.get(child, parent) != parent:
            raise ValueError(f'frame {child!r} has parent {self._parent[child]!r}; refused a second one {parent!r}')
        self._parent[child] = parent
        if stamp is None:
            self._static[child] = m
            return
        q, t = quaternion_from_matrix(m), m[:3, 3].copy()
        stamps, samples = self._stamps.setdefault(child, []), self._samples.setdefault(child, [])
        i = bisect.bisect_left(stamps, stamp - self._SAME_S)
        if i < len(stamps) and abs(stamps[i] - stamp) <= self._SAME_S:
            samples[i] = (q, t)
        else:
            stamps.insert(i, float(stamp))
            samples.insert(i, (q, t))
        cut = bisect.bisect_left(stamps, stamps[-1] - self.cache_s)
        del stamps[:cut], samples[:cut]

    def _edge(self, child: str, stamp: float | None) -> np.ndarray:
        if child in self._static:
            return self._static[child]
        stamps, samples = self._stamps[child], self._samples[child]
        edge = f'{self._parent[child]} -> {child}'
        if stamp is None:
            return matrix_from_quaternion(*samples[-1])
        if stamp > stamps[-1] + self._SAME_S:
            raise ExtrapolationError(f'{edge}: stamp {stamp:.6f} is newer than its last transform '
                                     f'{stamps[-1]:.6f}', future=True)
        i = bisect.bisect_left(stamps, stamp - self._SAME_S)
        if abs(stamps[i] - stamp) <= self._SAME_S:
            return matrix_from_quaternion(*samples[i])
        if i == 0 or stamps[i] - stamps[i - 1] > self.max_gap_s:
            raise ExtrapolationError(f'{edge}: no transforms within {self.max_gap_s} s around stamp {stamp:.6f}',
                                     future=False)
        w = (stamp - stamps[i - 1]) / (stamps[i] - stamps[i - 1])
        (q0, t0), (q1, t1) = samples[i - 1], samples[i]
        return matrix_from_quaternion(slerp(q0, q1, w), (1 - w) * t0 + w * t1)

    def _chain(self, frame: str) -> list[str]:
        out = [frame]
        while out[-1] in self._parent:
            out.append(self._parent[out[-1]])
            if len(out) > 1000:
                raise ValueError(f'the transforms above {frame!r} form a loop')
        return out

    def lookup(self, target: str, source: str, stamp: float | None = None) -> np.ndarray:
        """``target_T_source`` (4, 4) at ``stamp`` [s] (None: the newest of each transform).

        Raises :class:`FramesNotConnected` when no chain joins the frames, :class:`ExtrapolationError` when a
        dynamic transform on the chain has no samples around the stamp.
        """
        up_s, up_t = self._chain(source), self._chain(target)
        common = next((f for f in up_s if f in up_t), None)
        if common is None:
            raise FramesNotConnected(f'no transforms join {source!r} to {target!r} (known frames: '
                                     f'{sorted(self.frames)})')
        root_T_source = np.eye(4)
        for child in up_s[:up_s.index(common)]:
            root_T_source = self._edge(child, stamp) @ root_T_source
        root_T_target = np.eye(4)
        for child in up_t[:up_t.index(common)]:
            root_T_target = self._edge(child, stamp) @ root_T_target
        return np.linalg.inv(root_T_target) @ root_T_source
