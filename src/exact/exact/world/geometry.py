"""Convex solids for the scene (arm links, bucket, cone): construction and vectorised ray intersection."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Solid:
    """A convex polyhedron in world coordinates.

    ``faces`` index ``vertices`` counter-clockwise seen from outside (outward normals by the right-hand rule).
    """

    name: str
    vertices: np.ndarray  #: (V, 3) [m]
    faces: tuple[tuple[int, ...], ...]
    color: tuple[int, int, int]  #: RGB

    def face_normals(self) -> np.ndarray:
        """Outward unit normals (F, 3) (Newell's method)."""
        out = np.empty((len(self.faces), 3))
        for i, f in enumerate(self.faces):
            p = self.vertices[list(f)]
            q = np.roll(p, -1, axis=0)
            n = np.array([np.sum((p[:, 1] - q[:, 1]) * (p[:, 2] + q[:, 2])),
                          np.sum((p[:, 2] - q[:, 2]) * (p[:, 0] + q[:, 0])),
                          np.sum((p[:, 0] - q[:, 0]) * (p[:, 1] + q[:, 1]))])
            out[i] = n / max(np.linalg.norm(n), 1e-12)
        return out

    def planes(self) -> tuple[np.ndarray, np.ndarray]:
        """Half-spaces ``n . x <= d`` bounding the solid: normals (F, 3) and offsets (F,)."""
        n = self.face_normals()
        d = np.array([n[i] @ self.vertices[f[0]] for i, f in enumerate(self.faces)])
        return n, d


def _oriented(vertices: np.ndarray, faces: list[list[int]]) -> tuple[tuple[int, ...], ...]:
    """Faces reordered so that their normals point away from the centroid."""
    centre = vertices.mean(axis=0)
    out = []
    for f in faces:
        p = vertices[f]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        if np.linalg.norm(n) < 1e-12 and len(f) > 3:
            n = np.cross(p[2] - p[0], p[3] - p[0])
        out.append(tuple(f) if n @ (p.mean(axis=0) - centre) >= 0 else tuple(reversed(f)))
    return tuple(out)


def prism(name: str, profile: np.ndarray, origin: np.ndarray, axis_a: np.ndarray, axis_b: np.ndarray,
          axis_w: np.ndarray, width: float, color: tuple[int, int, int]) -> Solid:
    """Convex planar ``profile`` (P, 2) in (a, b) extruded by ``width`` along ``axis_w`` (centred on ``origin``)."""
    profile = np.asarray(profile, dtype=np.float64)
    base = origin[None, :] + profile[:, :1] * axis_a[None, :] + profile[:, 1:2] * axis_b[None, :]
    half = 0.5 * width * np.asarray(axis_w)
    verts = np.concatenate([base - half, base + half])
    p = len(profile)
    faces = [list(range(p)), list(range(p, 2 * p))]
    faces += [[i, (i + 1) % p, p + (i + 1) % p, p + i] for i in range(p)]
    return Solid(name, verts, _oriented(verts, faces), color)


def frustum(name: str, base_center: np.ndarray, height: float, r_bottom: float, r_top: float,
            color: tuple[int, int, int], sides: int = 8) -> Solid:
    """Upright truncated pyramid with ``sides`` sides approximating a cone [m]."""
    ang = np.arange(sides) * (2.0 * np.pi / sides)
    ring = np.stack([np.cos(ang), np.sin(ang), np.zeros(sides)], axis=-1)
    bottom = base_center[None, :] + r_bottom * ring
    top = base_center[None, :] + r_top * ring + np.array([0.0, 0.0, height])
    verts = np.concatenate([bottom, top])
    faces = [list(range(sides)), list(range(sides, 2 * sides))]
    faces += [[i, (i + 1) % sides, sides + (i + 1) % sides, sides + i] for i in range(sides)]
    return Solid(name, verts, _oriented(verts, faces), color)


def ray_solid_distance(origin: np.ndarray, directions: np.ndarray, solid: Solid) -> np.ndarray:
    """Distance along each ray ``origin + t * d`` to the first hit of ``solid`` (N,), inf where missed.

    ``directions`` (N, 3) need not be unit vectors; ``t`` is in their units. A ray starting inside gives 0.
    """
    n, d = solid.planes()
    denom = directions @ n.T  # (N, F)
    num = d - n @ origin  # (F,)
    with np.errstate(divide='ignore', invalid='ignore'):
        t = num[None, :] / denom
    entering = denom < 0
    exiting = denom > 0
    t_in = np.where(entering, t, -np.inf).max(axis=1)
    t_out = np.where(exiting, t, np.inf).min(axis=1)
    parallel_out = ((denom == 0) & (num[None, :] < 0)).any(axis=1)
    hit = (t_in <= t_out) & (t_out > 0) & ~parallel_out
    return np.where(hit, np.maximum(t_in, 0.0), np.inf)
