"""Work zones: oriented rectangles on the ground in world coordinates (dig zone, dump zone, crops).

A :class:`ZoneBox` has its own frame: origin at its centre, ``u`` along its ``length`` (rotated ``yaw`` from the
world x axis) and ``v`` along its ``width`` (90 deg left of ``u``). Elevation-map crops of a zone are images with
+u at the top and +v at the left, so a zone whose +u points away from the machine is seen as from the machine.
Plain geometry with no simulator state: it describes zones of a real site as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ZoneBox:
    """Oriented rectangle on the ground. Positions and sizes [m], yaw [rad]."""

    center_x: float
    center_y: float
    length: float  #: extent along the zone's u axis [m]
    width: float  #: extent along the zone's v axis [m]
    yaw: float = 0.0  #: heading of u from the world x axis, counter-clockwise [rad]

    def __post_init__(self) -> None:
        for name in ('center_x', 'center_y', 'yaw'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{name} must be finite, got {getattr(self, name)!r}')
        for name in ('length', 'width'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'{name} must be positive, got {v!r}')

    @property
    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """World unit vectors (2,) of the zone's u and v axes."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([c, s]), np.array([-s, c])

    def to_local(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) [m] to zone (u, v) [m], any matching shapes."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx = np.asarray(x, dtype=np.float64) - self.center_x
        dy = np.asarray(y, dtype=np.float64) - self.center_y
        return c * dx + s * dy, -s * dx + c * dy

    def to_world(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Zone (u, v) [m] to world (x, y) [m]."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        u = np.asarray(u, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        return self.center_x + c * u - s * v, self.center_y + s * u + c * v

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Boolean mask of the world points (x, y) inside the box (edges included)."""
        u, v = self.to_local(x, y)
        return (np.abs(u) <= 0.5 * self.length) & (np.abs(v) <= 0.5 * self.width)

    def corners(self) -> np.ndarray:
        """World (x, y) of the four corners (4, 2), counter-clockwise from (+u, +v)."""
        hu, hv = 0.5 * self.length, 0.5 * self.width
        u = np.array([hu, -hu, -hu, hu])
        v = np.array([hv, hv, -hv, -hv])
        x, y = self.to_world(u, v)
        return np.stack([x, y], axis=-1)

    def bounds(self) -> tuple[float, float, float, float]:
        """Axis-aligned world bounds (x_min, x_max, y_min, y_max) [m]."""
        c = self.corners()
        return float(c[:, 0].min()), float(c[:, 0].max()), float(c[:, 1].min()), float(c[:, 1].max())
