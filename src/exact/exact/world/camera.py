"""Front camera on the cab: renders the terrain, the soil, the arm and the traffic cone as an RGB image.

Method (numpy + cv2, one core):
    1. A *level* virtual camera (same position and yaw as the real one, no pitch or roll) sees vertical world
       planes as image columns. Each column marches its ground ray outwards at increasing depths, samples the
       height grid (bilinear) and projects it; a running minimum of the projected row gives occlusion, and the
       pixels each sample reveals follow with one ``np.repeat``. Colours come from a per-cell colour map
       (material: hard ground or loose soil; Lambert shading from a sun direction; fixed texture noise) with
       distance fog; rows above the terrain get a sky gradient.
    2. The arm and cone (convex solids, :mod:`exact.world.scene`) are filled face by face with
       ``cv2.fillConvexPoly`` and tested per pixel against a depth buffer (exact plane depth), so a bucket that
       digs below the surface disappears into it.
    3. The level image is warped to the real camera by the homography of the mount's pitch/roll (a pure
       rotation), ``cv2.warpPerspective``. With zero pitch and roll this step is skipped.

Image: (height, width, 3) uint8 **RGB**, row 0 at the top. Camera body frame x forward (optical axis), y left,
z up; :meth:`Camera.intrinsics` gives K for the OpenCV optical frame (x right, y down, z forward), pixel centres
at integer coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from exact.machine.kinematics import mount_transform, rotation_rpy
from exact.machine.params import ExcavatorParams, MountPose
from exact.world.geometry import Solid
from exact.world.scene import arm_solids, cone_solid
from exact.world.terrain import Terrain, bilinear_cells


@dataclass(frozen=True)
class CameraConfig:
    """Camera intrinsics and rendering settings. Angles [rad], distances [m], colours RGB 0..255."""

    width: int = 640  #: [px]
    height: int = 480  #: [px]
    hfov: float = math.radians(90.0)  #: horizontal field of view [rad]; pixels are square
    near: float = 0.25  #: near clipping distance [m]
    max_distance: float = 150.0  #: terrain beyond this depth is sky [m]
    fog_distance: float = 150.0  #: e-folding distance of the haze [m]
    step_scale: float = 1.0  #: multiplies the terrain sampling step (larger: faster, coarser)
    sun_azimuth: float = math.radians(135.0)  #: from world +x counter-clockwise [rad]
    sun_elevation: float = math.radians(50.0)  #: [rad]
    ambient: float = 0.45  #: share of light that is not directional
    ground_color: tuple[int, ...] = (132, 128, 104)  #: hard ground
    soil_color: tuple[int, ...] = (124, 90, 62)  #: loose soil (dig zone, dumped piles)
    sky_horizon: tuple[int, ...] = (198, 214, 232)
    sky_zenith: tuple[int, ...] = (92, 140, 210)
    texture: float = 0.06  #: relative brightness noise per terrain cell
    seed: int = 0  #: seed of the texture noise

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ValueError(f'image must be at least 8x8, got {self.width}x{self.height}')
        if not 0.1 < self.hfov < math.radians(150.0):
            raise ValueError(f'hfov must be within (0.1, 2.6) rad, got {self.hfov}')
        if not (self.near > 0 and self.max_distance > self.near and self.fog_distance > 0
                and self.step_scale > 0):
            raise ValueError('need near > 0, max_distance > near, fog_distance > 0, step_scale > 0')
        if not 0.0 <= self.ambient <= 1.0:
            raise ValueError(f'ambient must be within [0, 1], got {self.ambient}')
        for name in ('ground_color', 'soil_color', 'sky_horizon', 'sky_zenith'):
            col = getattr(self, name)
            if len(col) != 3 or not all(0 <= c <= 255 for c in col):
                raise ValueError(f'{name} must be three values in 0..255, got {col}')

    @property
    def focal(self) -> float:
        """Focal length [px]."""
        return 0.5 * self.width / math.tan(0.5 * self.hfov)


def _clip_near(poly: np.ndarray, near: float) -> np.ndarray:
    """Clip a polygon (M, 3) in a frame with depth along x to ``x >= near`` (Sutherland-Hodgman)."""
    inside = poly[:, 0] >= near
    if inside.all():
        return poly
    out = []
    m = len(poly)
    for i in range(m):
        p, q = poly[i], poly[(i + 1) % m]
        pin, qin = p[0] >= near, q[0] >= near
        if pin:
            out.append(p)
        if pin != qin:
            t = (near - p[0]) / (q[0] - p[0])
            out.append(p + t * (q - p))
    return np.array(out) if out else np.empty((0, 3))


class Camera:
    """Renders the cab camera's image of a :class:`Terrain` with the arm at joints ``q``."""

    def __init__(self, machine: ExcavatorParams, config: CameraConfig | None = None,
                 mount: MountPose | None = None) -> None:
        self.machine = machine
        self.config = config if config is not None else CameraConfig()
        self.mount = mount if mount is not None else machine.camera_mount
        c = self.config
        self.f = c.focal
        self._r_lb = rotation_rpy(self.mount.roll, self.mount.pitch, 0.0)  # body axes in the level frame
        self._setup_level_view()
        az, el = c.sun_azimuth, c.sun_elevation
        self._sun = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        self._depth_cache: dict[tuple[float, float], np.ndarray] = {}
        self._color_cache: tuple[int, int, np.ndarray] | None = None
        self._texture_cache: dict[int, np.ndarray] = {}

    # --- geometry -------------------------------------------------------------------------------------------
    def _setup_level_view(self) -> None:
        c = self.config
        w, h, f = c.width, c.height, self.f
        self.warp = abs(self.mount.pitch) > 1e-12 or abs(self.mount.roll) > 1e-12
        if not self.warp:
            self.level_cx, self.level_cy, self.level_w, self.level_h = 0.5 * w, 0.5 * h, w, h
            self._m = None
            return
        corners = np.array([[0, 0], [w, 0], [0, h], [w, h]], dtype=np.float64)
        rays = np.stack([np.ones(4), (0.5 * w - corners[:, 0]) / f, (0.5 * h - corners[:, 1]) / f])
        lv = self._r_lb @ rays
        if np.any(lv[0] < 0.05):
            raise ValueError('camera pitch/roll too large for the field of view (a corner looks backwards)')
        ul = -f * lv[1] / lv[0]
        vl = -f * lv[2] / lv[0]
        self.level_cx = -math.floor(ul.min()) + 2.0
        self.level_cy = -math.floor(vl.min()) + 2.0
        self.level_w = int(math.ceil(ul.max() + self.level_cx)) + 2
        self.level_h = int(math.ceil(vl.max() + self.level_cy)) + 2
        # homography: real pixel (index coords) -> level pixel (index coords)
        a = np.array([[0.0, 0.0, 1.0], [-1.0 / f, 0.0, 0.5 * w / f], [0.0, -1.0 / f, 0.5 * h / f]])
        a = a @ np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])
        b = np.array([[self.level_cx, -f, 0.0], [self.level_cy, 0.0, -f], [1.0, 0.0, 0.0]])
        b = np.array([[1.0, 0.0, -0.5], [0.0, 1.0, -0.5], [0.0, 0.0, 1.0]]) @ b
        self._m = b @ self._r_lb @ a

    def pose(self, swing: float) -> np.ndarray:
        """``world_T_camera`` (4, 4) of the camera body frame (x forward, y left, z up) at ``swing`` [rad]."""
        return mount_transform(self.mount, swing)

    def intrinsics(self) -> np.ndarray:
        """K (3, 3) of the OpenCV optical frame (x right, y down, z forward), pixel centres at integers."""
        c = self.config
        return np.array([[self.f, 0.0, 0.5 * c.width - 0.5], [0.0, self.f, 0.5 * c.height - 0.5], [0, 0, 1.0]])

    def project(self, points: np.ndarray, swing: float) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) (x right, y down) and depths (N,) [m] of world points (N, 3)."""
        t = np.linalg.inv(self.pose(swing))
        p = np.asarray(points, dtype=np.float64) @ t[:3, :3].T + t[:3, 3]
        k = self.intrinsics()
        with np.errstate(divide='ignore', invalid='ignore'):
            x = k[0, 2] - self.f * p[:, 1] / p[:, 0]
            y = k[1, 2] - self.f * p[:, 2] / p[:, 0]
        return np.stack([x, y], axis=-1), p[:, 0]

    def _depths(self, terrain: Terrain) -> np.ndarray:
        key = (terrain.cell, terrain.config.half_size)
        d = self._depth_cache.get(key)
        if d is None:
            c = self.config
            cell, s = terrain.cell, c.step_scale
            h_ref = max(self.mount.z, 0.5)
            grid_r = math.sqrt(2.0) * terrain.config.half_size + math.hypot(self.mount.x, self.mount.y)
            out = [c.near]
            x = c.near
            while x < c.max_distance:
                if x < grid_r:
                    step = min(max(1.5 * x * x / (self.f * h_ref), 0.7 * cell), 2.0 * cell)
                else:
                    step = max(2.0 * cell, 0.05 * x)
                x += s * step
                out.append(x)
            d = np.array(out)
            self._depth_cache[key] = d
        return d

    # --- colours --------------------------------------------------------------------------------------------
    def _terrain_colors(self, terrain: Terrain) -> np.ndarray:
        """Colours (n * n + 1, 3) float32 of the cells (row-major) and of the plain beyond the grid (cached)."""
        cache = self._color_cache
        if cache is not None and cache[0] == id(terrain) and cache[1] == terrain.revision:
            return cache[2]
        c = self.config
        h = terrain.height
        gy, gx = np.gradient(h, terrain.cell)
        s = self._sun
        lam = (s[2] - gx * s[0] - gy * s[1]) / np.sqrt(gx * gx + gy * gy + 1.0)
        shade = c.ambient + (1.0 - c.ambient) * np.maximum(lam, 0.0)
        tex = self._texture_cache.get(terrain.n)
        if tex is None:
            rng = np.random.default_rng(c.seed)
            tex = (1.0 + c.texture * np.clip(rng.standard_normal((terrain.n, terrain.n)), -2.5, 2.5))
            self._texture_cache[terrain.n] = tex
        loose = (h - terrain.floor) > 0.01
        ground = np.asarray(c.ground_color, dtype=np.float32)
        soil = np.asarray(c.soil_color, dtype=np.float32)
        base = np.where(loose[..., None], soil, ground) * (shade * tex)[..., None]
        plain = ground * (c.ambient + (1.0 - c.ambient) * max(float(s[2]), 0.0))
        col = np.concatenate([base.reshape(-1, 3), plain[None, :]]).astype(np.float32)
        self._color_cache = (id(terrain), terrain.revision, col)
        return col

    def _sky_rows(self) -> np.ndarray:
        c = self.config
        rows = np.arange(self.level_h) + 0.5
        elev = np.arctan((self.level_cy - rows) / self.f)
        t = np.clip(elev / math.radians(60.0), 0.0, 1.0)[:, None]
        return (np.asarray(c.sky_horizon) * (1 - t) + np.asarray(c.sky_zenith) * t).astype(np.uint8)

    # --- rendering ------------------------------------------------------------------------------------------
    def render(self, terrain: Terrain, q: np.ndarray | list | tuple, payload: float = 0.0, show_cone: bool = True,
               extra_solids: tuple[Solid, ...] = ()) -> np.ndarray:
        """The camera image (height, width, 3) uint8 RGB with the machine at joints ``q`` (4,) [rad].

        Args:
            terrain: the site (heights, soil layers).
            q: joints (swing, boom, stick, bucket) [rad]; the camera swings with the cab.
            payload: soil in the bucket [m^3] (drawn heaped in it).
            show_cone: draw the terrain's traffic cone.
            extra_solids: more convex solids to draw (world coordinates).
        """
        q = np.asarray(q, dtype=np.float64)
        swing = float(q[0])
        pose = self.pose(swing)
        cam = pose[:3, 3]
        yaw = swing + self.mount.yaw
        fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        img, idx, depths = self._render_terrain(terrain, cam, fwd, left)
        solids = list(arm_solids(self.machine, q, payload))
        if show_cone:
            solids.append(cone_solid(terrain.cone, terrain.cone_base_z))
        solids.extend(extra_solids)
        zbuf = np.full(idx.shape, np.inf, dtype=np.float32)  # depth of the solids drawn so far
        for solid in solids:
            self._draw_solid(img, zbuf, idx, depths, solid, cam, fwd, left)
        if self._m is not None:
            img = cv2.warpPerspective(img, self._m, (self.config.width, self.config.height),
                                      flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)
        return np.ascontiguousarray(img[..., :3])

    def _render_terrain(self, terrain: Terrain, cam: np.ndarray, fwd: np.ndarray,
                        left: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Level-view terrain image (H, W, 4) uint8 (RGB + padding), sample index per pixel and sample depths."""
        c = self.config
        f, wl, hl = self.f, self.level_w, self.level_h
        d_all = self._depths(terrain)
        zmax = float(terrain.height.max())
        tan_low = (hl - self.level_cy) / f  # tangent of the depression of the lowest pixel row
        k0 = 0
        if cam[2] > zmax and tan_low > 0:
            d_vis = (cam[2] - zmax) / tan_low
            k0 = max(int(np.searchsorted(d_all, d_vis)) - 1, 0)
        d = d_all[k0:]
        nk = len(d)
        lat = (self.level_cx - (np.arange(wl) + 0.5)) / f
        # continuous cell coordinates of the samples (K, W), bilinear heights, nearest cells for colour
        n = terrain.n
        gx0 = (cam[0] - terrain.x[0]) / terrain.cell
        gy0 = (cam[1] - terrain.y[0]) / terrain.cell
        fx = gx0 + d[:, None] * ((fwd[0] + lat * left[0]) / terrain.cell)[None, :]
        fy = gy0 + d[:, None] * ((fwd[1] + lat * left[1]) / terrain.cell)[None, :]
        outside = (fx < -0.5) | (fx > n - 0.5) | (fy < -0.5) | (fy > n - 0.5)
        h0, i, tx, ty = bilinear_cells(terrain.height, fx, fy)
        v = self.level_cy - f * (h0 - cam[2]) / d[:, None]
        cm = np.minimum.accumulate(v, axis=0)
        top = np.clip(np.ceil(cm - 0.5), 0, hl).astype(np.int32)
        covered = hl - top  # rows covered from the bottom after each sample (K, W)
        counts = np.empty((wl, nk + 1), dtype=np.int32)
        counts[:, 0] = covered[0]
        counts[:, 1:nk] = (covered[1:] - covered[:-1]).T
        counts[:, nk] = hl - covered[-1]  # sky
        idx = np.repeat(np.tile(np.arange(nk + 1, dtype=np.int32), wl), counts.ravel())
        idx = np.ascontiguousarray(idx.reshape(wl, hl)[:, ::-1].T)  # (H, W) sample index per pixel, nk = sky
        # sample colours: nearest cell (outside the grid: plain ground), with haze; packed as uint32
        cell = i + (tx > 0.5) + n * (ty > 0.5)
        cell[outside] = n * n
        cols = self._terrain_colors(terrain)[cell]  # (K, W, 3)
        haze = (1.0 - np.exp(-d / c.fog_distance)).astype(np.float32)[:, None, None]
        cols -= (cols - np.asarray(c.sky_horizon, dtype=np.float32)) * haze
        table = np.zeros((nk * wl + hl, 4), dtype=np.uint8)
        table[:nk * wl, :3] = cols.reshape(-1, 3)
        table[nk * wl:, :3] = self._sky_rows()
        table32 = table.view(np.uint32).ravel()
        flat = idx * wl + np.arange(wl, dtype=np.int32)[None, :]
        sky_index = (nk * wl + np.arange(hl, dtype=np.int32))[:, None]
        flat = np.where(idx == nk, sky_index, flat)
        img = table32[flat].view(np.uint8).reshape(hl, wl, 4)
        return img, idx, np.append(d, np.inf).astype(np.float32)

    def _draw_solid(self, img: np.ndarray, zbuf: np.ndarray, idx: np.ndarray, depths: np.ndarray, solid: Solid,
                    cam: np.ndarray, fwd: np.ndarray, left: np.ndarray) -> None:
        c = self.config
        f, wl, hl = self.f, self.level_w, self.level_h
        rel = solid.vertices - cam
        lv = np.stack([rel @ fwd, rel @ left, rel[:, 2]], axis=-1)  # level frame: depth, left, up
        if lv[:, 0].max() < c.near:
            return
        normals = solid.face_normals()
        base = np.asarray(solid.color, dtype=np.float64)
        for face, n in zip(solid.faces, normals):
            poly = lv[list(face)]
            nl = np.array([n @ fwd, n @ left, n[2]])
            cpl = float(nl @ poly[0])  # face plane: nl . p = cpl (level frame)
            if cpl >= 0.0:
                continue  # back face (or edge-on)
            poly = _clip_near(poly, c.near)
            if len(poly) < 3:
                continue
            u = self.level_cx - f * poly[:, 1] / poly[:, 0] - 0.5
            vv = self.level_cy - f * poly[:, 2] / poly[:, 0] - 0.5
            x0, x1 = max(int(math.floor(u.min())), 0), min(int(math.ceil(u.max())) + 1, wl)
            y0, y1 = max(int(math.floor(vv.min())), 0), min(int(math.ceil(vv.max())) + 1, hl)
            if x0 >= x1 or y0 >= y1:
                continue
            mask = np.zeros((y1 - y0, x1 - x0), dtype=np.uint8)
            pts = np.round(np.stack([u - x0, vv - y0], axis=-1) * 16.0).astype(np.int32)
            cv2.fillConvexPoly(mask, pts, 1, lineType=cv2.LINE_8, shift=4)
            ys, xs = np.nonzero(mask)
            if len(ys) == 0:
                continue
            gx = xs + x0
            gy = ys + y0
            denom = nl[0] + nl[1] * (self.level_cx - (gx + 0.5)) / f + nl[2] * (self.level_cy - (gy + 0.5)) / f
            with np.errstate(divide='ignore', invalid='ignore'):
                depth = np.where(denom < -1e-9, cpl / denom, poly[:, 0].mean())
            depth = np.maximum(depth, c.near)
            vis = (depth < zbuf[gy, gx]) & (depth < depths[idx[gy, gx]])
            if not vis.any():
                continue
            gy, gx = gy[vis], gx[vis]
            shade = c.ambient + (1.0 - c.ambient) * max(float(n @ self._sun), 0.0)
            img[gy, gx, :3] = np.clip(base * shade, 0, 255).astype(np.uint8)
            zbuf[gy, gx] = depth[vis]
