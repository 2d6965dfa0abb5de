"""Parameters of the virtual 21.5 t excavator: arm geometry, joint limits and speeds, bucket, sensor mounts.

One frozen dataclass, :class:`ExcavatorParams`, loaded from ``params/machine/excavator_21t.yaml`` with
:func:`load_excavator`. The defaults equal that file, so ``ExcavatorParams()`` is the same machine.

Dimensions follow the CAT 320 / Volvo EC240 class (boom 5.7 m, stick 2.9 m, bucket tip radius 1.5 m, bucket
about 1 m^3); joint limits are the Volvo EC240 ones. Frames and angle conventions are documented in
:mod:`exact.machine.kinematics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from exact.config import load_dataclass
from exact.resources import params_dir

#: Default parameter file of the machine.
DEFAULT_EXCAVATOR_FILE = 'machine/excavator_21t.yaml'


def _finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f'{name} must be finite, got {value!r}')


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} must be a positive number, got {value!r}')


@dataclass(frozen=True)
class MountPose:
    """Pose of a sensor in the cab frame (origin on the ground at the swing axis, x forward, y left, z up).

    The cab frame swings with the upper structure: at swing 0 it equals the world frame. The sensor's body frame
    is x forward (optical axis), y left, z up; it is rotated from the cab frame by yaw about z, then pitch about
    the new y, then roll about the new x (REP-103 roll/pitch/yaw). ``pitch > 0`` tilts the sensor down.
    """

    x: float  #: forward of the swing axis [m]
    y: float  #: left of the arm plane [m]
    z: float  #: above the ground [m]
    roll: float = 0.0  #: [rad]
    pitch: float = 0.0  #: [rad], positive looks down
    yaw: float = 0.0  #: [rad], positive looks left

    def __post_init__(self) -> None:
        for name in ('x', 'y', 'z', 'roll', 'pitch', 'yaw'):
            _finite(name, getattr(self, name))
        if abs(self.pitch) >= math.pi / 2:
            raise ValueError(f'pitch must be within (-pi/2, pi/2), got {self.pitch}')


@dataclass(frozen=True)
class ExcavatorParams:
    """Geometry, limits and sensor mounts of the excavator. Lengths [m], angles [rad], speeds [rad/s].

    Joint order everywhere is ``exact.constants.JOINT_NAMES`` = (swing, boom, stick, bucket).
    """

    name: str = 'excavator_21t'
    #: Operating mass [kg] (informational; the hydraulics model owns the dynamics).
    mass: float = 21500.0
    #: Boom foot pin: forward of the swing axis [m] (in the arm plane, no lateral offset).
    boom_foot_x: float = 0.40
    #: Boom foot pin height above the ground [m].
    boom_foot_z: float = 2.00
    #: Boom foot pin to boom tip (stick) pin [m].
    boom_length: float = 5.70
    #: Stick pin to bucket pin [m].
    stick_length: float = 2.90
    #: Bucket pin to bucket tip (cutting edge) [m].
    bucket_length: float = 1.50
    #: Bucket width across the arm plane [m].
    bucket_width: float = 1.20
    #: Heaped bucket capacity [m^3].
    bucket_capacity: float = 1.00
    #: Lower joint limits (swing, boom, stick, bucket) [rad]; swing may be -.inf (unlimited).
    joint_min: tuple[float, ...] = (-math.pi, -1.05, 0.68, -0.96)
    #: Upper joint limits [rad]; swing may be .inf (unlimited).
    joint_max: tuple[float, ...] = (math.pi, 0.79, 2.76, 2.19)
    #: Largest joint speed magnitudes [rad/s].
    max_speed: tuple[float, ...] = (1.2, 0.5, 0.8, 1.3)
    #: A comfortable resting pose (bucket above the ground in front) [rad]; the simulator's default start.
    rest_pose: tuple[float, ...] = (0.0, 0.48, 1.57, 1.51)
    #: Boom cross-section (width across the arm plane, height in the plane) [m], for rendering and LiDAR.
    boom_section: tuple[float, ...] = (0.60, 0.75)
    #: Stick cross-section (width, height) [m].
    stick_section: tuple[float, ...] = (0.45, 0.55)
    #: Bucket side profile as (a, b) points [m]: a along the pin->tip line, b towards the bucket's back (the
    #: side opposite the mouth). Must be convex and contain the pin (0, 0) and the tip (bucket_length, 0).
    bucket_profile: tuple[tuple[float, ...], ...] = (
        (0.0, 0.0), (0.15, 0.55), (0.60, 0.85), (1.15, 0.70), (1.50, 0.0))
    #: Front camera on the cab, looking forward along the arm.
    camera_mount: MountPose = field(default_factory=lambda: MountPose(
        x=0.55, y=1.05, z=2.85, roll=0.0, pitch=0.30, yaw=-0.05))
    #: LiDAR on the cab roof (level: only yaw is supported by the simulated LiDAR).
    lidar_mount: MountPose = field(default_factory=lambda: MountPose(
        x=0.30, y=0.95, z=3.30, roll=0.0, pitch=0.0, yaw=0.0))

    def __post_init__(self) -> None:
        # tuple[float, ...] hints (not fixed-length ones): lengths are checked here
        for name, n in (('joint_min', 4), ('joint_max', 4), ('max_speed', 4), ('rest_pose', 4), ('boom_section', 2),
                        ('stick_section', 2)):
            if len(getattr(self, name)) != n:
                raise ValueError(f'{name} must have {n} values, got {len(getattr(self, name))}')
        if any(len(p) != 2 for p in self.bucket_profile):
            raise ValueError('bucket_profile points must be [a, b] pairs')
        _positive('mass', self.mass)
        _finite('boom_foot_x', self.boom_foot_x)
        _positive('boom_foot_z', self.boom_foot_z)
        for name in ('boom_length', 'stick_length', 'bucket_length', 'bucket_width', 'bucket_capacity'):
            _positive(name, getattr(self, name))
        for i, (lo, hi) in enumerate(zip(self.joint_min, self.joint_max)):
            if math.isnan(lo) or math.isnan(hi) or not lo < hi:
                raise ValueError(f'joint_min[{i}] must be below joint_max[{i}], got {lo} and {hi}')
            if i > 0 and not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError(f'only swing may be unlimited; joint {i} limits are {lo}..{hi}')
        for i, v in enumerate(self.max_speed):
            _positive(f'max_speed[{i}]', v)
        for i, v in enumerate(self.rest_pose):
            _finite(f'rest_pose[{i}]', v)
            if not self.joint_min[i] <= v <= self.joint_max[i]:
                raise ValueError(f'rest_pose[{i}] = {v} is outside the joint limits')
        for name in ('boom_section', 'stick_section'):
            for v in getattr(self, name):
                _positive(name, v)
        self._check_profile()

    def _check_profile(self) -> None:
        pts = self.bucket_profile
        if len(pts) < 3:
            raise ValueError('bucket_profile needs at least 3 points')
        if (abs(pts[0][0]) > 1e-9 or abs(pts[0][1]) > 1e-9 or abs(pts[-1][0] - self.bucket_length) > 1e-6
                or abs(pts[-1][1]) > 1e-9):
            raise ValueError('bucket_profile must start at the pin (0, 0) and end at the tip (bucket_length, 0)')
        n = len(pts)
        signs = set()
        for i in range(n):
            (x0, y0), (x1, y1), (x2, y2) = pts[i], pts[(i + 1) % n], pts[(i + 2) % n]
            cross = (x1 - x0) * (y2 - y1) - (y1 - y0) * (x2 - x1)
            if abs(cross) > 1e-12:
                signs.add(cross > 0)
        if len(signs) != 1:
            raise ValueError('bucket_profile must be a convex polygon')


def load_excavator(path: str | Path | None = None) -> ExcavatorParams:
    """Load :class:`ExcavatorParams` from YAML (default ``params/machine/excavator_21t.yaml``)."""
    return load_dataclass(ExcavatorParams, path if path is not None else params_dir() / DEFAULT_EXCAVATOR_FILE)
