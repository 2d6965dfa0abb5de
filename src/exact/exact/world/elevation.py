"""Elevation maps from point clouds: zone grids and the colour images the policy reads.

Works on points from any source (the simulated LiDAR or a recorded bag): give points in the frame the zones are
defined in (use :func:`transform_points` with ``world_T_lidar`` first), the zone boxes and the settings.

Grid layout of a zone (:class:`exact.world.zones.ZoneBox`): row ``i`` runs from the zone's +u edge (top) to its
-u edge, column ``j`` from the +v edge (left) to -v, cells of ``length / rows`` by ``width / cols`` [m] with
``rows = round(length / resolution)``. Images keep that layout (top = +u, left = +v), stretched to the image size:
for the default zones (u pointing away from the machine) the map looks like the zone seen from the cab.
Colours: heights ``z_min`` .. ``z_max`` [m] through a cv2 colour map, RGB uint8; empty cells ``empty_color``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from exact.world.zones import ZoneBox

_REDUCE = ('max', 'mean', 'min')
_INTERP = {'nearest': cv2.INTER_NEAREST, 'linear': cv2.INTER_LINEAR}


@dataclass(frozen=True)
class ElevationMapConfig:
    """How zone elevation maps are built and drawn."""

    resolution: float = 0.10  #: grid cell size [m]
    reduce: str = 'max'  #: height of a cell from its points: 'max', 'mean' or 'min'
    fill_iterations: int = 2  #: empty cells filled from the mean of filled neighbours, this many rings
    image_width: int = 640  #: [px]
    image_height: int = 480  #: [px]
    z_min: float = -1.0  #: height drawn with the first colour [m]
    z_max: float = 1.5  #: height drawn with the last colour [m]
    colormap: str = 'jet'  #: a cv2 colour map name (jet, turbo, viridis, ...)
    empty_color: tuple[int, ...] = (0, 0, 0)  #: RGB of cells without points
    interpolation: str = 'linear'  #: 'nearest' (blocky cells) or 'linear' when stretching the grid

    def __post_init__(self) -> None:
        if not self.resolution > 0:
            raise ValueError(f'resolution must be > 0, got {self.resolution}')
        if self.reduce not in _REDUCE:
            raise ValueError(f'reduce must be one of {_REDUCE}, got {self.reduce!r}')
        if self.fill_iterations < 0:
            raise ValueError('fill_iterations must be >= 0')
        if self.image_width < 1 or self.image_height < 1:
            raise ValueError('image size must be positive')
        if not self.z_max > self.z_min:
            raise ValueError(f'z_max ({self.z_max}) must be above z_min ({self.z_min})')
        if not hasattr(cv2, f'COLORMAP_{self.colormap.upper()}'):
            raise ValueError(f'unknown colormap {self.colormap!r} (cv2.COLORMAP_* names, e.g. jet, turbo)')
        if len(self.empty_color) != 3 or not all(0 <= v <= 255 for v in self.empty_color):
            raise ValueError(f'empty_color must be three values in 0..255, got {self.empty_color}')
        if self.interpolation not in _INTERP:
            raise ValueError(f'interpolation must be one of {sorted(_INTERP)}, got {self.interpolation!r}')


@dataclass(frozen=True)
class ElevationGrid:
    """Heights of one zone: (rows, cols) float32 [m], NaN where no point fell (see the module docstring)."""

    heights: np.ndarray
    counts: np.ndarray  #: points per cell (rows, cols) int32
    zone: ZoneBox

    @property
    def cell_size(self) -> tuple[float, float]:
        """(along u, along v) [m]."""
        return self.zone.length / self.heights.shape[0], self.zone.width / self.heights.shape[1]

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) of the cell centres, each (rows, cols) [m]."""
        rows, cols = self.heights.shape
        du, dv = self.cell_size
        u = 0.5 * self.zone.length - (np.arange(rows) + 0.5) * du
        v = 0.5 * self.zone.width - (np.arange(cols) + 0.5) * dv
        uu, vv = np.meshgrid(u, v, indexing='ij')
        return self.zone.to_world(uu, vv)


def transform_points(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``transform`` (4, 4) applied to points (N, 3); returns float32 (N, 3)."""
    t = np.asarray(transform, dtype=np.float64)
    if t.shape != (4, 4):
        raise ValueError(f'transform must be 4x4, got shape {t.shape}')
    p = _check_points(points)
    return (p.astype(np.float64) @ t[:3, :3].T + t[:3, 3]).astype(np.float32)


def _check_points(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points)
    if p.ndim != 2 or p.shape[1] < 3:
        raise ValueError(f'points must have shape (N, 3) (x, y, z [m]), got {p.shape}')
    return p[:, :3]


def elevation_grid(points: np.ndarray, zone: ZoneBox, resolution: float, reduce: str = 'max') -> ElevationGrid:
    """Bin points (N, 3) [m] (in the zone's frame of reference) into the zone's grid; non-finite points skipped."""
    if reduce not in _REDUCE:
        raise ValueError(f'reduce must be one of {_REDUCE}, got {reduce!r}')
    if not resolution > 0:
        raise ValueError(f'resolution must be > 0, got {resolution}')
    p = _check_points(points).astype(np.float64, copy=False)
    rows = max(1, int(round(zone.length / resolution)))
    cols = max(1, int(round(zone.width / resolution)))
    finite = np.isfinite(p).all(axis=1)
    p = p[finite]
    u, v = zone.to_local(p[:, 0], p[:, 1])
    i = np.floor((0.5 * zone.length - u) * (rows / zone.length)).astype(np.int64)
    j = np.floor((0.5 * zone.width - v) * (cols / zone.width)).astype(np.int64)
    ok = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
    lin = i[ok] * cols + j[ok]
    z = p[ok, 2]
    counts = np.bincount(lin, minlength=rows * cols)
    if reduce == 'mean':
        sums = np.bincount(lin, weights=z, minlength=rows * cols)
        with np.errstate(invalid='ignore', divide='ignore'):
            h = sums / counts
    else:
        h = np.full(rows * cols, -np.inf if reduce == 'max' else np.inf)
        (np.maximum if reduce == 'max' else np.minimum).at(h, lin, z)
    h = np.where(counts > 0, h, np.nan).astype(np.float32).reshape(rows, cols)
    return ElevationGrid(heights=h, counts=counts.astype(np.int32).reshape(rows, cols), zone=zone)


def fill_holes(heights: np.ndarray, iterations: int) -> np.ndarray:
    """Copy of ``heights`` with NaN cells next to filled ones set to their filled neighbours' mean, ``iterations``
    rings deep (3x3 neighbourhood)."""
    h = np.array(heights, dtype=np.float32)
    for _ in range(iterations):
        empty = np.isnan(h)
        if not empty.any() or empty.all():
            break
        valid = (~empty).astype(np.float32)
        vals = np.where(empty, 0.0, h).astype(np.float32)
        s = cv2.boxFilter(vals, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
        n = cv2.boxFilter(valid, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
        grow = empty & (n > 0)
        h[grow] = s[grow] / n[grow]
    return h


def render_elevation(heights: np.ndarray, config: ElevationMapConfig | None = None) -> np.ndarray:
    """Colour image (image_height, image_width, 3) uint8 RGB of a height grid (rows, cols) [m] (NaN = empty)."""
    c = config if config is not None else ElevationMapConfig()
    h = np.asarray(heights, dtype=np.float32)
    if h.ndim != 2 or h.size == 0:
        raise ValueError(f'heights must be a non-empty 2-D grid, got shape {h.shape}')
    empty = np.isnan(h)
    norm = np.clip((np.where(empty, c.z_min, h) - c.z_min) / (c.z_max - c.z_min), 0.0, 1.0)
    size = (c.image_width, c.image_height)
    big = cv2.resize(norm, size, interpolation=_INTERP[c.interpolation])
    gray = np.round(big * 255.0).astype(np.uint8)
    bgr = cv2.applyColorMap(gray, getattr(cv2, f'COLORMAP_{c.colormap.upper()}'))
    rgb = bgr[..., ::-1]
    if empty.any():
        mask = cv2.resize(empty.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST).astype(bool)
        rgb = np.where(mask[..., None], np.asarray(c.empty_color, dtype=np.uint8), rgb)
    return np.ascontiguousarray(rgb)


class ElevationMapper:
    """Zone maps from a point cloud: ``images(points)`` -> {zone name: (H, W, 3) uint8 RGB}."""

    def __init__(self, zones: dict[str, ZoneBox], config: ElevationMapConfig | None = None) -> None:
        if not zones:
            raise ValueError('ElevationMapper needs at least one zone')
        for name, zone in zones.items():
            if not isinstance(zone, ZoneBox):
                raise ValueError(f'zone {name!r} must be a ZoneBox, got {type(zone).__name__}')
        self.zones = dict(zones)
        self.config = config if config is not None else ElevationMapConfig()

    def grids(self, points: np.ndarray) -> dict[str, ElevationGrid]:
        """Filled grids per zone (holes filled ``fill_iterations`` rings deep)."""
        c = self.config
        p = _check_points(points)
        out = {}
        for name, zone in self.zones.items():
            x0, x1, y0, y1 = zone.bounds()
            m = (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)  # cheap pre-cut
            g = elevation_grid(p[m], zone, c.resolution, c.reduce)
            if c.fill_iterations:
                g = ElevationGrid(heights=fill_holes(g.heights, c.fill_iterations), counts=g.counts, zone=zone)
            out[name] = g
        return out

    def images(self, points: np.ndarray) -> dict[str, np.ndarray]:
        """Colour images per zone, (image_height, image_width, 3) uint8 RGB."""
        return {name: render_elevation(g.heights, self.config) for name, g in self.grids(points).items()}

