"""Spinning multi-beam LiDAR on the cab roof: point clouds of the terrain, the arm and the cone.

Frames: points are returned in the **LiDAR frame** (origin at the sensor, x forward along the cab heading plus
the mount yaw, y left, z up; level, as the cab is level on this flat site). ``LidarScan.world_T_lidar`` (4, 4)
maps them to the world frame; :meth:`LidarScan.world_points` does it.

Method: each azimuth column is a vertical half-plane through the sensor. Marching the column's ground line
outwards, the running maximum of the terrain's elevation angle (as a tangent) is non-decreasing, so the first
terrain hit of each beam is one ``np.searchsorted`` over all columns at once; the hit is refined by linear
interpolation of ray height minus terrain height between the two samples around it. Arm and cone are convex
solids intersected exactly (slab test) for the beams whose azimuth can reach them. Rays leaving the grid give
no return; returns outside [min_range, max_range] are dropped. Range noise is Gaussian, seeded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exact.machine.kinematics import mount_transform
from exact.machine.params import ExcavatorParams, MountPose
from exact.world.geometry import Solid, ray_solid_distance
from exact.world.scene import arm_solids, cone_solid
from exact.world.terrain import Terrain, bilinear_cells


@dataclass(frozen=True)
class LidarConfig:
    """Beam pattern and noise. Angles [rad], ranges [m]."""

    channels: int = 128  #: beams, evenly spaced in elevation
    elevation_min: float = math.radians(-45.0)  #: lowest beam [rad]
    elevation_max: float = math.radians(15.0)  #: highest beam [rad]
    azimuth_samples: int = 1024  #: columns per revolution (or per ``azimuth_fov``)
    azimuth_fov: float = 2.0 * math.pi  #: horizontal field of view centred on the sensor's x axis [rad]
    min_range: float = 0.5  #: [m]
    max_range: float = 80.0  #: [m]
    range_noise: float = 0.02  #: standard deviation of the range noise [m]
    dropout: float = 0.0  #: probability that a return is lost
    seed: int = 0  #: seed of the noise generator

    def __post_init__(self) -> None:
        if self.channels < 1 or self.azimuth_samples < 1:
            raise ValueError('channels and azimuth_samples must be >= 1')
        lim = math.radians(80.0)
        if not -lim <= self.elevation_min <= self.elevation_max <= lim:
            raise ValueError('need -80 deg <= elevation_min <= elevation_max <= 80 deg')
        if not 0 < self.azimuth_fov <= 2 * math.pi:
            raise ValueError(f'azimuth_fov must be within (0, 2 pi], got {self.azimuth_fov}')
        if not 0 <= self.min_range < self.max_range:
            raise ValueError('need 0 <= min_range < max_range')
        if self.range_noise < 0 or not 0 <= self.dropout < 1:
            raise ValueError('need range_noise >= 0 and 0 <= dropout < 1')

    def elevations(self) -> np.ndarray:
        """Beam elevation angles (channels,) [rad], lowest first."""
        if self.channels == 1:
            return np.array([0.5 * (self.elevation_min + self.elevation_max)])
        return np.linspace(self.elevation_min, self.elevation_max, self.channels)

    def azimuths(self) -> np.ndarray:
        """Column azimuths (azimuth_samples,) [rad] in the sensor frame, counter-clockwise from x."""
        step = self.azimuth_fov / self.azimuth_samples
        return -0.5 * self.azimuth_fov + (np.arange(self.azimuth_samples) + 0.5) * step


@dataclass(frozen=True)
class LidarScan:
    """One revolution's returns."""

    points: np.ndarray  #: (N, 3) float32 [m] in the LiDAR frame
    ring: np.ndarray  #: (N,) int16 beam index (0 = lowest beam)
    world_T_lidar: np.ndarray  #: (4, 4) float64

    def world_points(self) -> np.ndarray:
        """The points in the world frame (N, 3) float32."""
        t = self.world_T_lidar
        return (self.points.astype(np.float64) @ t[:3, :3].T + t[:3, 3]).astype(np.float32)


class Lidar:
    """Simulated LiDAR mounted on the cab (``machine.lidar_mount`` unless ``mount`` is given)."""

    def __init__(self, machine: ExcavatorParams, config: LidarConfig | None = None,
                 mount: MountPose | None = None) -> None:
        self.machine = machine
        self.config = config if config is not None else LidarConfig()
        self.mount = mount if mount is not None else machine.lidar_mount
        if abs(self.mount.roll) > 1e-9 or abs(self.mount.pitch) > 1e-9:
            raise ValueError('the simulated LiDAR must be mounted level (roll = pitch = 0); '
                             'tilt its beam pattern with elevation_min/elevation_max instead')
        c = self.config
        self._elev = c.elevations()
        self._tan = np.tan(self._elev)
        self._az = c.azimuths()
        self.rng = np.random.default_rng(c.seed)

    def reset(self, seed: int | None = None) -> None:
        """Restart the noise generator (from ``seed``, default the configured one)."""
        self.rng = np.random.default_rng(self.config.seed if seed is None else seed)

    def pose(self, swing: float) -> np.ndarray:
        """``world_T_lidar`` (4, 4) at ``swing`` [rad]."""
        return mount_transform(self.mount, swing)

    def scan(self, terrain: Terrain, q: np.ndarray | list | tuple, show_arm: bool = True, show_cone: bool = True,
             payload: float = 0.0, extra_solids: tuple[Solid, ...] = (),
             rng: np.random.Generator | None = None) -> LidarScan:
        """Scan the site with the machine at joints ``q`` (4,) [rad]; noise from ``rng`` (default: own generator)."""
        c = self.config
        rng = self.rng if rng is None else rng
        q = np.asarray(q, dtype=np.float64)
        pose = self.pose(float(q[0]))
        origin = pose[:3, 3]
        yaw = float(q[0]) + self.mount.yaw
        rng_t = self._terrain_ranges(terrain, origin, yaw)  # (J, A) slant range, inf = no return
        world_az = yaw + self._az
        cos_e = np.cos(self._elev)[:, None]
        sin_e = np.sin(self._elev)[:, None]
        solids = list(arm_solids(self.machine, q, payload)) if show_arm else []
        if show_cone:
            solids.append(cone_solid(terrain.cone, terrain.cone_base_z))
        solids.extend(extra_solids)
        for solid in solids:
            cols = self._columns_towards(solid, origin, world_az)
            if cols.size == 0:
                continue
            az = world_az[cols][None, :]
            sub = np.stack([cos_e * np.cos(az), cos_e * np.sin(az), np.broadcast_to(sin_e, (len(sin_e), len(cols)))],
                           axis=-1).reshape(-1, 3)  # unit directions (J * C, 3)
            t = ray_solid_distance(origin, sub, solid).reshape(len(self._elev), len(cols))
            rng_t[:, cols] = np.minimum(rng_t[:, cols], t)
        r = rng_t
        if c.range_noise > 0:
            r = r + rng.normal(0.0, c.range_noise, size=r.shape)
        keep = np.isfinite(rng_t) & (r >= c.min_range) & (r <= c.max_range)
        if c.dropout > 0:
            keep &= rng.random(r.shape) >= c.dropout
        jj, aa = np.nonzero(keep)
        rr = r[jj, aa]
        ce = np.cos(self._elev)[jj]
        pts = np.stack([rr * ce * np.cos(self._az[aa]), rr * ce * np.sin(self._az[aa]),
                        rr * np.sin(self._elev[jj])], axis=-1).astype(np.float32)
        return LidarScan(points=pts, ring=jj.astype(np.int16), world_T_lidar=pose)

    def _columns_towards(self, solid: Solid, origin: np.ndarray, world_az: np.ndarray) -> np.ndarray:
        """Indices of the azimuth columns that can hit ``solid`` (its angular span seen from ``origin``)."""
        rel = solid.vertices[:, :2] - origin[:2]
        if np.min(np.hypot(rel[:, 0], rel[:, 1])) < 0.3:
            return np.arange(len(world_az))
        ang = np.arctan2(rel[:, 1], rel[:, 0])
        mid = math.atan2(float(np.sin(ang).sum()), float(np.cos(ang).sum()))
        off = (ang - mid + np.pi) % (2 * np.pi) - np.pi
        lo, hi = off.min(), off.max()
        if hi - lo > np.pi:
            return np.arange(len(world_az))
        col_off = (world_az - mid + np.pi) % (2 * np.pi) - np.pi
        pad = self.config.azimuth_fov / self.config.azimuth_samples
        return np.nonzero((col_off >= lo - pad) & (col_off <= hi + pad))[0]

    def _terrain_ranges(self, terrain: Terrain, origin: np.ndarray, yaw: float) -> np.ndarray:
        """Slant range of each beam's first terrain hit (J, A) [m], inf where none inside the grid."""
        n, cell = terrain.n, terrain.cell
        zs = float(origin[2])
        zmax = float(terrain.height.max())
        rho_max = math.sqrt(2.0) * terrain.config.half_size + math.hypot(origin[0], origin[1]) + cell
        rho_min = max(self.config.min_range * math.cos(float(self._elev.max())), 0.5 * cell)
        low = float(self._tan.min())
        if zs > zmax and low < 0:
            rho_min = max(rho_min, (zs - zmax) / -low - cell)
        rho = np.arange(rho_min, rho_max, cell)  # (K,)
        world_az = yaw + self._az
        gx = (origin[0] - terrain.x[0]) / cell + rho[:, None] * (np.cos(world_az) / cell)[None, :]
        gy = (origin[1] - terrain.y[0]) / cell + rho[:, None] * (np.sin(world_az) / cell)[None, :]
        outside = (gx < 0) | (gx > n - 1) | (gy < 0) | (gy > n - 1)
        h = bilinear_cells(terrain.height, gx, gy)[0]
        tan_e = (h - zs) / rho[:, None]  # (K, A) tangent of the terrain's elevation angle
        tan_e[outside] = -1e3
        np.clip(tan_e, -1e3, 1e3, out=tan_e)
        cmx = np.maximum.accumulate(tan_e, axis=0)
        nk, na = cmx.shape
        span = 2.5e3  # > range of the clipped tangents: column blocks never overlap
        keys = (cmx.T + (np.arange(na) * span)[:, None]).ravel()
        queries = (self._tan[None, :] + (np.arange(na) * span)[:, None])  # (A, J)
        k = np.searchsorted(keys, queries.ravel(), side='left').reshape(na, -1) - (np.arange(na) * nk)[:, None]
        hit = k < nk
        kk = np.clip(k, 1, nk - 1)
        a = np.broadcast_to(np.arange(na)[:, None], kk.shape)
        te0, te1 = tan_e[kk - 1, a], tan_e[kk, a]
        tb = self._tan[None, :]
        f0 = rho[kk - 1] * (tb - te0)  # ray height above the terrain: > 0 before the hit
        f1 = rho[kk] * (tb - te1)  # <= 0 at the hit
        with np.errstate(divide='ignore', invalid='ignore'):
            t = np.where(f0 - f1 > 0, f0 / (f0 - f1), 1.0)
        rho_hit = rho[kk - 1] + np.clip(t, 0.0, 1.0) * cell
        rho_hit = np.where(k == 0, rho[0], rho_hit)
        slant = rho_hit / np.cos(self._elev)[None, :]
        return np.where(hit, slant, np.inf).T  # (J, A)
