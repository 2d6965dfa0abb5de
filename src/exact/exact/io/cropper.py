"""LiDAR point clouds -> dig/dump elevation images, the LiDAR pose taken from TF or from the swing joint.

The zones are boxes in the world frame (``params/machine/worksite.yaml``). A cloud in the world frame is cropped
as it is. A cloud in the LiDAR frame (what the simulator and the recorded bags publish: the sensor turns with
the upper structure) is mapped to the world with ``world_T_lidar = mount_transform(lidar_mount, swing)``, the swing
[rad] at the cloud's stamp interpolated linearly between the two joint states around it (exact at equal stamps,
as the simulator stamps both). A cloud newer than the last joint state waits for the next one (at most
``max_pending`` clouds wait); a cloud with no joint states around it within ``max_joint_gap_s`` is dropped and
counted in ``dropped``. No tf tree is needed: the cab is level on the site, so the swing is the whole pose.

With a transform buffer (``tf``, an ``exact.machine.frames.TransformBuffer`` the node fills from /tf and
/tf_static) the pose is ``tf.lookup(world_frame, lidar_frame, stamp)`` whenever the buffer joins the two frames: a
cloud newer than the last transform waits as above, one between transforms too far apart is dropped
(``no_transform``). The mount of the machine file and the swing are the fallback while no transforms join them.
A waiting cloud is posed by whichever source can first pose it (at start-up, before /tf joins the frames, that
may be the machine file). ``poses`` counts the crops by where their pose came from ('tf', 'machine_file').
"""

from __future__ import annotations

import bisect
from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np

from exact.data import schema
from exact.machine.frames import ExtrapolationError, FramesNotConnected, TransformBuffer
from exact.machine.kinematics import mount_transform
from exact.machine.params import ExcavatorParams, load_excavator
from exact.world.elevation import ElevationMapConfig, ElevationMapper, transform_points
from exact.world.worksite import load_sensors_config, load_worksite_config
from exact.world.zones import ZoneBox

_SAME_S = 1e-6  # stamps this close are the same sample [s]


def _default_zone(name: str) -> ZoneBox:
    terrain = load_worksite_config().terrain
    return terrain.dig_zone if name == 'dig' else terrain.dump_zone


@dataclass(frozen=True)
class CropperConfig:
    """Zones, map settings and frames of :class:`ElevationCropper`.

    Attributes:
        dig_zone: dig-zone box in the world frame (default: ``params/machine/worksite.yaml``).
        dump_zone: dump-zone box in the world frame (default: the worksite file).
        elevation: grid resolution, image size and colours (default: ``params/machine/sensors.yaml``).
        world_frame: frame id of clouds already in the world frame.
        lidar_frame: frame id of clouds in the LiDAR frame (transformed with the swing).
        max_joint_gap_s: the swing is interpolated only between joint states at most this far apart [s].
        max_pending: LiDAR-frame clouds that may wait for a newer joint state; the oldest beyond is dropped.
        history_s: joint states kept for the interpolation [s].
    """

    dig_zone: ZoneBox = field(default_factory=lambda: _default_zone('dig'))
    dump_zone: ZoneBox = field(default_factory=lambda: _default_zone('dump'))
    elevation: ElevationMapConfig = field(default_factory=lambda: load_sensors_config().elevation)
    world_frame: str = schema.FRAME_MAP
    lidar_frame: str = schema.FRAME_LIDAR
    max_joint_gap_s: float = 0.25
    max_pending: int = 5
    history_s: float = 5.0

    def __post_init__(self) -> None:
        if not self.world_frame or not self.lidar_frame or self.world_frame == self.lidar_frame:
            raise ValueError(f'world_frame ({self.world_frame!r}) and lidar_frame ({self.lidar_frame!r}) must be '
                             'distinct non-empty frame ids')
        if not self.max_joint_gap_s > 0 or not self.history_s >= self.max_joint_gap_s:
            raise ValueError(f'need max_joint_gap_s > 0 and history_s >= max_joint_gap_s [s], got '
                             f'{self.max_joint_gap_s}, {self.history_s}')
        if self.max_pending < 1:
            raise ValueError(f'max_pending must be >= 1, got {self.max_pending}')


@dataclass(frozen=True)
class CropResult:
    """Elevation images of one cloud."""

    stamp: float  #: the cloud's stamp [s]
    images: dict[str, np.ndarray]  #: {'dig': (H, W, 3) uint8 RGB, 'dump': ...}
    swing: float | None  #: swing used for the LiDAR pose [rad]; None for world-frame clouds and TF poses
    pose: str = 'machine_file'  #: where the LiDAR pose came from: 'tf', 'machine_file' or 'world' (no pose)


class ElevationCropper:
    """Feed joint states (:meth:`add_swing`) and clouds (:meth:`add_cloud`); both return the finished crops."""

    def __init__(self, config: CropperConfig | None = None, machine: ExcavatorParams | None = None,
                 tf: TransformBuffer | None = None) -> None:
        self.config = config if config is not None else CropperConfig()
        self.mapper = ElevationMapper({'dig': self.config.dig_zone, 'dump': self.config.dump_zone},
                                      self.config.elevation)
        self.mount = (machine if machine is not None else load_excavator()).lidar_mount
        self._t: list[float] = []
        self._swing: list[float] = []
        self._pending: deque[tuple[float, np.ndarray]] = deque()
        self.tf = tf
        #: clouds dropped, by reason ('no_joint_state', 'no_transform', 'waited_too_long')
        self.dropped: Counter[str] = Counter()
        #: crops of LiDAR-frame clouds by the source of their pose ('tf', 'machine_file')
        self.poses: Counter[str] = Counter()

    @property
    def pending(self) -> int:
        """LiDAR-frame clouds waiting for a joint state."""
        return len(self._pending)

    def add_swing(self, stamp: float, swing: float) -> list[CropResult]:
        """A measured swing [rad] at ``stamp`` [s]; returns the crops of clouds that were waiting for it."""
        if not np.isfinite(swing):
            raise ValueError(f'swing must be finite, got {swing}')
        i = bisect.bisect_left(self._t, stamp)
        if i < len(self._t) and abs(self._t[i] - stamp) <= _SAME_S:
            self._swing[i] = float(swing)
        else:
            self._t.insert(i, float(stamp))
            self._swing.insert(i, float(swing))
        cut = bisect.bisect_left(self._t, self._t[-1] - self.config.history_s)
        del self._t[:cut], self._swing[:cut]
        return self.drain()

    def add_cloud(self, stamp: float, points: np.ndarray, frame_id: str) -> list[CropResult]:
        """A cloud (N, 3) [m] in ``frame_id``; returns the crops now finished (this one, unless it must wait)."""
        c = self.config
        if frame_id == c.world_frame:
            return [CropResult(stamp, self.mapper.images(points), None, 'world')]
        if frame_id != c.lidar_frame:
            raise ValueError(f'point cloud frame {frame_id!r} is neither the world frame {c.world_frame!r} nor the '
                             f'LiDAR frame {c.lidar_frame!r}')
        self._pending.append((float(stamp), np.asarray(points)))
        out = self.drain()
        while len(self._pending) > c.max_pending:
            self._pending.popleft()
            self.dropped['waited_too_long'] += 1
        return out

    def swing_at(self, stamp: float) -> float | None:
        """Swing [rad] at ``stamp`` [s] from the joint states around it; None if there are none close enough.

        Raises LookupError if ``stamp`` is newer than the last joint state (a later one may still come).
        """
        if not self._t or stamp > self._t[-1] + _SAME_S:
            raise LookupError('no joint state at or after the stamp yet')
        i = bisect.bisect_left(self._t, stamp - _SAME_S)
        if abs(self._t[i] - stamp) <= _SAME_S:
            return self._swing[i]
        if i == 0 or self._t[i] - self._t[i - 1] > self.config.max_joint_gap_s:
            return None
        w = (stamp - self._t[i - 1]) / (self._t[i] - self._t[i - 1])
        return (1.0 - w) * self._swing[i - 1] + w * self._swing[i]

    def _pose(self, stamp: float) -> tuple[np.ndarray | None, float | None, str]:
        """(world_T_lidar or None to drop, swing, source) at ``stamp``; LookupError: wait for newer data."""
        c = self.config
        if self.tf is not None:
            try:
                return self.tf.lookup(c.world_frame, c.lidar_frame, stamp), None, 'tf'
            except FramesNotConnected:
                pass  # no transforms join the frames (yet): the machine file's mount and the swing
            except ExtrapolationError as exc:
                if exc.future:
                    raise
                return None, None, 'no_transform'
        swing = self.swing_at(stamp)
        if swing is None:
            return None, None, 'no_joint_state'
        return mount_transform(self.mount, swing), swing, 'machine_file'

    def drain(self) -> list[CropResult]:
        """Crops of the waiting clouds whose pose is known now (call after new transforms reach ``tf``)."""
        out = []
        while self._pending:
            stamp, points = self._pending[0]
            try:
                world_T_lidar, swing, source = self._pose(stamp)
            except LookupError:
                break
            self._pending.popleft()
            if world_T_lidar is None:
                self.dropped[source] += 1
                continue
            self.poses[source] += 1
            world = transform_points(world_T_lidar, points)
            out.append(CropResult(stamp, self.mapper.images(world), swing, source))
        return out
