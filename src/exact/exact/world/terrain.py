"""The work site's ground: a height grid with a dig zone of loose soil, a dump zone and a traffic cone.

Grid: square cells of ``cell`` [m] covering ``[-half_size, half_size]^2`` around the swing axis; arrays are
indexed ``[iy, ix]`` (row along world y, column along world x, like an image seen from above with +y down),
cell centres at ``x[ix]``, ``y[iy]``. Heights are float64 [m] so that soil volume is conserved to rounding.

Three height layers:
    ``height``: the current surface (changed by the soil model).
    ``original``: the surface at construction (reference for dug and dumped volumes).
    ``floor``: the hard ground; soil between ``floor`` and ``height`` is loose: the bucket can dig it and it
    slumps to the angle of repose. In the dig zone the floor lies ``loose_depth`` below the ground, elsewhere it
    is the original surface (so only dumped soil is loose there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from exact.world.zones import ZoneBox


@dataclass(frozen=True)
class ConeConfig:
    """Traffic cone standing on the ground (the reach task's target). [m]"""

    x: float = 6.5
    y: float = -3.0
    height: float = 0.70
    base_radius: float = 0.18
    top_radius: float = 0.03

    def __post_init__(self) -> None:
        for name in ('x', 'y'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{name} must be finite')
        if not (self.height > 0 and self.base_radius > 0 and 0 <= self.top_radius <= self.base_radius):
            raise ValueError('cone needs height > 0 and 0 <= top_radius <= base_radius (> 0)')


@dataclass(frozen=True)
class TerrainConfig:
    """Shape of the work site. Lengths [m]."""

    #: The grid covers [-half_size, half_size] in x and y [m].
    half_size: float = 12.0
    #: Cell size [m].
    cell: float = 0.10
    #: Seed of the ground undulation and soil bumps.
    seed: int = 0
    #: Amplitude of the smooth ground undulation [m] and its typical wavelength [m].
    ground_roughness: float = 0.04
    ground_wavelength: float = 6.0
    #: Patch of loose soil in front of the machine.
    dig_zone: ZoneBox = field(default_factory=lambda: ZoneBox(7.0, 0.0, 3.0, 4.0, 0.0))
    #: Area where the soil is dumped (to the left, swing +90 deg; u points away from the machine).
    dump_zone: ZoneBox = field(default_factory=lambda: ZoneBox(0.0, 6.5, 3.0, 4.0, math.pi / 2))
    #: Loose soil heaped above the ground in the dig zone [m], its sloping rim [m] and bumps on it [m].
    soil_mound_height: float = 0.25
    soil_mound_taper: float = 0.60
    soil_roughness: float = 0.05
    #: Depth of loose (diggable) soil below the ground in the dig zone [m].
    loose_depth: float = 1.20
    #: The traffic cone.
    cone: ConeConfig = field(default_factory=ConeConfig)

    def __post_init__(self) -> None:
        if not (self.cell > 0 and self.half_size > 2 * self.cell):
            raise ValueError(f'need cell > 0 and half_size > 2 cells, got cell={self.cell}, '
                             f'half_size={self.half_size}')
        n = 2.0 * self.half_size / self.cell
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f'2 * half_size ({2 * self.half_size}) must be a multiple of cell ({self.cell})')
        for name in ('ground_roughness', 'soil_mound_height', 'soil_roughness', 'loose_depth'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        for name in ('ground_wavelength', 'soil_mound_taper'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
        for name in ('dig_zone', 'dump_zone'):
            x0, x1, y0, y1 = getattr(self, name).bounds()
            if min(x0, y0) < -self.half_size or max(x1, y1) > self.half_size:
                raise ValueError(f'{name} must lie inside the grid (+-{self.half_size} m)')
        if max(abs(self.cone.x), abs(self.cone.y)) > self.half_size:
            raise ValueError('cone must stand inside the grid')


def _waves(rng: np.random.Generator, x: np.ndarray, y: np.ndarray, amplitude: float, wavelength: float,
           n: int = 8) -> np.ndarray:
    """Sum of ``n`` random plane waves, RMS about ``amplitude / 2``."""
    out = np.zeros(np.broadcast_shapes(x.shape, y.shape))
    for _ in range(n):
        ang = rng.uniform(0, 2 * np.pi)
        lam = wavelength * rng.uniform(0.5, 1.5)
        k = 2 * np.pi / lam
        out += np.sin(k * (np.cos(ang) * x + np.sin(ang) * y) + rng.uniform(0, 2 * np.pi))
    return out * (amplitude / math.sqrt(2.0 * n))


def bilinear_cells(grid: np.ndarray, gx: np.ndarray, gy: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bilinear values of the square grid ``grid`` (n, n) at continuous cell coordinates (the renderers' sampler).

    ``gx`` (column) and ``gy`` (row) are float arrays of one shape, in cells from the centre of cell 0; they are
    clipped into [0, n - 1] in place (no copies on the hot path). Returns (values, i, tx, ty): the interpolated
    values, the flat index ``iy * n + ix`` of each sample's lower cell and the fractions towards the next column
    and row (the nearest cell is ``i + (tx > 0.5) + n * (ty > 0.5)``).
    """
    n = grid.shape[0]
    np.clip(gx, 0.0, n - 1.0, out=gx)
    np.clip(gy, 0.0, n - 1.0, out=gy)
    ix = np.minimum(gx.astype(np.int32), n - 2)
    iy = np.minimum(gy.astype(np.int32), n - 2)
    tx = gx - ix
    ty = gy - iy
    i = iy * n + ix
    flat = grid.ravel()
    h = flat[i]
    h += (flat[i + 1] - h) * tx
    h1 = flat[i + n]
    h1 += (flat[i + n + 1] - h1) * tx
    h += (h1 - h) * ty
    return h, i, tx, ty


class Terrain:
    """Height grid of the work site (see the module docstring for layout and layers)."""

    def __init__(self, config: TerrainConfig | None = None) -> None:
        self.config = config if config is not None else TerrainConfig()
        c = self.config
        self.cell = float(c.cell)
        self.cell_area = self.cell * self.cell
        self.n = int(round(2.0 * c.half_size / c.cell))
        #: Cell-centre coordinates along x (columns) and y (rows) [m].
        self.x = -c.half_size + (np.arange(self.n) + 0.5) * self.cell
        self.y = self.x.copy()
        self.dig_zone = c.dig_zone
        self.dump_zone = c.dump_zone
        self.cone = c.cone
        self._masks: dict[ZoneBox, np.ndarray] = {}
        ground, mound = self._generate()
        self.original = ground + mound
        self.original.flags.writeable = False
        dig = self.zone_mask(self.dig_zone)
        self.floor = np.where(dig, ground - c.loose_depth, self.original)
        self.floor.flags.writeable = False
        self.height = self.original.copy()
        #: Incremented whenever ``height`` changes (renderers can cache on it).
        self.revision = 0
        self.cone_base_z = float(self.height_at(c.cone.x, c.cone.y))

    def _generate(self) -> tuple[np.ndarray, np.ndarray]:
        c = self.config
        rng = np.random.default_rng(c.seed)
        xx, yy = np.meshgrid(self.x, self.y)
        ground = _waves(rng, xx, yy, c.ground_roughness, c.ground_wavelength)
        u, v = self.dig_zone.to_local(xx, yy)
        inset = np.minimum(0.5 * self.dig_zone.length - np.abs(u), 0.5 * self.dig_zone.width - np.abs(v))
        s = np.clip(inset / c.soil_mound_taper, 0.0, 1.0)
        s = s * s * (3.0 - 2.0 * s)  # smoothstep rim
        bumps = _waves(rng, xx, yy, c.soil_roughness, 1.5, n=10)
        mound = s * np.maximum(c.soil_mound_height + bumps, 0.0)
        return ground, mound

    # --- geometry -------------------------------------------------------------------------------------------
    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the grid's outer edges [m]."""
        h = self.config.half_size
        return -h, h, -h, h

    def cell_index(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(iy, ix, inside) of the cells containing world points; indices are clipped into the grid."""
        fx = np.floor((np.asarray(x) + self.config.half_size) / self.cell).astype(np.int64)
        fy = np.floor((np.asarray(y) + self.config.half_size) / self.cell).astype(np.int64)
        inside = (fx >= 0) & (fx < self.n) & (fy >= 0) & (fy < self.n)
        return np.clip(fy, 0, self.n - 1), np.clip(fx, 0, self.n - 1), inside

    def height_at(self, x: np.ndarray | float, y: np.ndarray | float,
                  layer: np.ndarray | None = None) -> np.ndarray:
        """Bilinear height [m] of ``layer`` (default: the current surface) at world (x, y); clamped at the edges."""
        grid = self.height if layer is None else layer
        n = self.n
        fx = np.clip((np.asarray(x, dtype=np.float64) - self.x[0]) / self.cell, 0.0, n - 1.0)
        fy = np.clip((np.asarray(y, dtype=np.float64) - self.y[0]) / self.cell, 0.0, n - 1.0)
        ix = np.minimum(fx.astype(np.int64), n - 2)
        iy = np.minimum(fy.astype(np.int64), n - 2)
        tx = fx - ix
        ty = fy - iy
        flat = grid.ravel()
        i = iy * n + ix
        h00 = flat[i]
        h01 = flat[i + 1]
        h10 = flat[i + n]
        h11 = flat[i + n + 1]
        return (h00 * (1 - tx) + h01 * tx) * (1 - ty) + (h10 * (1 - tx) + h11 * tx) * ty

    def zone_mask(self, zone: ZoneBox) -> np.ndarray:
        """Boolean (n, n) mask of the cells whose centres lie in ``zone`` (cached, read-only)."""
        mask = self._masks.get(zone)
        if mask is None:
            xx, yy = np.meshgrid(self.x, self.y)
            mask = zone.contains(xx, yy)
            mask.flags.writeable = False
            self._masks[zone] = mask
        return mask

    # --- volumes --------------------------------------------------------------------------------------------
    def volume(self) -> float:
        """Volume between z = 0 and the surface over the whole grid [m^3] (signed)."""
        return float(self.height.sum() * self.cell_area)

    def added_volume(self, zone: ZoneBox) -> float:
        """Soil above the original surface inside ``zone`` [m^3] (e.g. dumped into the dump zone)."""
        m = self.zone_mask(zone)
        return float(np.maximum(self.height[m] - self.original[m], 0.0).sum() * self.cell_area)

    def removed_volume(self, zone: ZoneBox) -> float:
        """Soil missing below the original surface inside ``zone`` [m^3] (e.g. dug out of the dig zone)."""
        m = self.zone_mask(zone)
        return float(np.maximum(self.original[m] - self.height[m], 0.0).sum() * self.cell_area)

    def rebase(self) -> None:
        """Make the current surface the reference ``original`` (the soil model does this once after settling a
        freshly generated terrain to the angle of repose)."""
        self.original = self.height.copy()
        self.original.flags.writeable = False
        self.revision += 1

    def reset(self) -> None:
        """Restore the original surface."""
        self.height[...] = self.original
        self.revision += 1
