"""Soil and bucket: digging, carrying and dumping with exact volume conservation.

Model (one call of :meth:`SoilModel.step` per simulation step):
    Cut: the cutting edge is a rectangle ``bucket_width`` wide (across the arm plane) and ``edge_depth`` deep
    (along it) centred at the bucket tip. It is swept from the previous tip position to the current one; every
    cell whose centre it passes is lowered to the edge height, never below the hard floor (loose soil only), and
    the volume goes into the bucket, scaled down to the remaining capacity. A full bucket cuts nothing (it slides
    through the soil). No cutting while the bucket pours.
    Pour: when the bucket mouth faces down by more than ``dump_angle`` below the horizontal, payload leaves at a
    rate growing linearly from 0 to ``pour_rate`` over ``dump_ramp`` more, spread evenly over a
    ``pour_footprint`` rectangle below the bucket centre.
    Slump: loose soil steeper than ``repose_angle`` between 4-neighbours (and diagonals) flows downhill, never
    below the hard floor; relaxation runs a few iterations per step in a window around recent changes.
Every change moves the same float amount out of one place and into another, so ``terrain.volume() + payload``
is constant up to float rounding (see :meth:`SoilModel.total_volume`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exact.machine.kinematics import forward_kinematics
from exact.machine.params import ExcavatorParams
from exact.world.terrain import Terrain

Window = tuple[int, int, int, int]  # (row0, row1, col0, col1), half-open cell ranges


@dataclass(frozen=True)
class SoilConfig:
    """Soil behaviour. Angles [rad], lengths [m], volumes [m^3]."""

    #: Angle of repose of loose soil [rad] (35 deg).
    repose_angle: float = math.radians(35.0)
    #: Depth of the cutting footprint along the arm plane [m].
    edge_depth: float = 0.30
    #: The bucket pours when its mouth normal points more than this below the horizontal [rad].
    dump_angle: float = math.radians(25.0)
    #: Pour rate rises from 0 to ``pour_rate`` over this further angle [rad].
    dump_ramp: float = math.radians(25.0)
    #: Largest pour rate [m^3/s].
    pour_rate: float = 2.5
    #: Area the poured soil falls on, (along the arm plane, across it) [m], centred below the bucket.
    pour_footprint: tuple[float, ...] = (0.8, 1.0)
    #: Relaxation iterations per step, and the fraction of a slope's excess moved per iteration.
    relax_iterations: int = 4
    relax_rate: float = 0.25
    #: Slope excess below which soil counts as settled [m].
    settle_tolerance: float = 1e-3
    #: Most samples along one step's sweep of the cutting edge.
    max_sweep_samples: int = 48

    def __post_init__(self) -> None:
        if not 0.05 < self.repose_angle < 1.4:
            raise ValueError(f'repose_angle must be within (0.05, 1.4) rad, got {self.repose_angle}')
        if not (self.edge_depth > 0 and self.pour_rate > 0 and self.dump_ramp > 0):
            raise ValueError('edge_depth, pour_rate and dump_ramp must be > 0')
        if not -math.pi / 2 < self.dump_angle < math.pi / 2:
            raise ValueError(f'dump_angle must be within (-pi/2, pi/2), got {self.dump_angle}')
        if len(self.pour_footprint) != 2 or min(self.pour_footprint) <= 0:
            raise ValueError(f'pour_footprint must be two positive lengths, got {self.pour_footprint}')
        if self.relax_iterations < 0 or not 0 < self.relax_rate <= 0.5:
            raise ValueError('relax_iterations must be >= 0 and relax_rate within (0, 0.5]')
        if self.settle_tolerance <= 0 or self.max_sweep_samples < 1:
            raise ValueError('settle_tolerance must be > 0 and max_sweep_samples >= 1')


@dataclass(frozen=True)
class SoilStep:
    """What one :meth:`SoilModel.step` changed."""

    cut: float  #: volume dug from the terrain into the bucket [m^3]
    poured: float  #: volume poured from the bucket onto the terrain [m^3]
    payload: float  #: soil in the bucket after the step [m^3]
    pouring: bool  #: the bucket mouth was open past the dump angle
    settling: bool  #: slopes are still relaxing (more steps will change the terrain)
    changed: Window | None  #: cells modified this step (rows, cols half-open), None if none


def _union(a: Window | None, b: Window | None) -> Window | None:
    if a is None:
        return b
    if b is None:
        return a
    return min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3])


class SoilModel:
    """Bucket-soil interaction on a :class:`Terrain`; holds the bucket payload [m^3]."""

    def __init__(self, terrain: Terrain, machine: ExcavatorParams, config: SoilConfig | None = None) -> None:
        self.terrain = terrain
        self.machine = machine
        self.config = config if config is not None else SoilConfig()
        self.capacity = float(machine.bucket_capacity)
        self.payload = 0.0
        self._prev_tip: np.ndarray | None = None
        self._pending: Window | None = None
        c = self.config
        self._t = math.tan(c.repose_angle) * terrain.cell  # largest stable step between neighbours [m]
        self._td = self._t * math.sqrt(2.0)  # ... between diagonal neighbours
        al, bl = slice(1, None), slice(None, -1)
        every = slice(None)
        self._pairs = (  # (slices of the higher-index cell a, of its neighbour b, stable step) per direction
            ((every, al), (every, bl), self._t),
            ((al, every), (bl, every), self._t),
            ((al, al), (bl, bl), self._td),
            ((al, bl), (bl, al), self._td),
        )
        fresh = terrain.revision == 0
        self._settle_all()
        if fresh:  # a generated terrain: its settled surface is the reference for dug/dumped volumes
            terrain.rebase()

    # --- bookkeeping ----------------------------------------------------------------------------------------
    def total_volume(self) -> float:
        """Terrain volume plus payload [m^3]: constant up to float rounding."""
        return self.terrain.volume() + self.payload

    def reset(self, payload: float = 0.0) -> None:
        """Forget the previous tip (no sweep from it), set the payload [m^3] and re-check the terrain's slopes
        (call after ``terrain.reset()`` or any outside edit of ``terrain.height``)."""
        if not 0.0 <= payload <= self.capacity:
            raise ValueError(f'payload must be within [0, {self.capacity}] m^3, got {payload}')
        self.payload = float(payload)
        self._prev_tip = None
        n = self.terrain.n
        self._pending = self._unsettled(self.terrain.height, self.terrain.floor, (0, n, 0, n))

    @property
    def settling(self) -> bool:
        """True while some loose slope is steeper than the angle of repose."""
        return self._pending is not None

    # --- per-step interaction -------------------------------------------------------------------------------
    def step(self, q: np.ndarray | list | tuple, dt: float) -> SoilStep:
        """Advance the soil by ``dt`` [s] with the machine at joints ``q`` (4,) [rad] (see the module docstring)."""
        pts = forward_kinematics(self.machine, q)
        q = np.asarray(q, dtype=np.float64)
        pitch = float(q[1] - q[2] - q[3])
        pin, tip = pts[3], pts[4]
        return self.interact(tip, float(q[0]), pitch, 0.5 * (pin[:2] + tip[:2]), dt)

    def interact(self, tip: np.ndarray, heading: float, bucket_pitch: float, bucket_center_xy: np.ndarray,
                 dt: float) -> SoilStep:
        """Lower-level step: bucket tip (3,) [m], arm heading [rad], bucket pitch [rad], bucket centre (2,) [m]."""
        if not (dt >= 0 and math.isfinite(dt)):
            raise ValueError(f'dt must be finite and >= 0, got {dt}')
        tip = np.asarray(tip, dtype=np.float64)
        c = self.config
        below = math.asin(max(-1.0, min(1.0, math.cos(bucket_pitch))))  # mouth angle below the horizontal
        pouring = below > c.dump_angle
        cut = poured = 0.0
        changed: Window | None = None
        if pouring:
            if self.payload > 0.0:
                frac = min(1.0, (below - c.dump_angle) / c.dump_ramp)
                amount = min(self.payload, c.pour_rate * frac * dt)
                if self.payload - amount < 1e-9:
                    amount = self.payload
                if amount > 0.0:
                    changed = self._deposit(np.asarray(bucket_center_xy, dtype=np.float64), heading, amount)
                    self.payload -= amount  # exactly 0.0 when the rest was poured
                    poured = amount
        else:
            cut, changed = self._cut(tip, heading)
        self._prev_tip = tip.copy()
        if changed is not None:
            self.terrain.revision += 1
            self._pending = _union(self._pending, self._grow(changed, 1))
        relaxed = self._relax(c.relax_iterations)
        changed = _union(changed, relaxed)
        return SoilStep(cut=cut, poured=poured, payload=self.payload, pouring=pouring,
                        settling=self._pending is not None, changed=changed)

    # --- cutting and pouring --------------------------------------------------------------------------------
    def _grow(self, w: Window, k: int) -> Window:
        n = self.terrain.n
        return max(w[0] - k, 0), min(w[1] + k, n), max(w[2] - k, 0), min(w[3] + k, n)

    def _window_of(self, xs: np.ndarray, ys: np.ndarray, margin: float) -> Window | None:
        t = self.terrain
        h = t.config.half_size
        c0 = int(math.floor((xs.min() - margin + h) / t.cell))
        c1 = int(math.floor((xs.max() + margin + h) / t.cell)) + 1
        r0 = int(math.floor((ys.min() - margin + h) / t.cell))
        r1 = int(math.floor((ys.max() + margin + h) / t.cell)) + 1
        c0, r0 = max(c0, 0), max(r0, 0)
        c1, r1 = min(c1, t.n), min(r1, t.n)
        if c0 >= c1 or r0 >= r1:
            return None
        return r0, r1, c0, c1

    def _cut(self, tip: np.ndarray, heading: float) -> tuple[float, Window | None]:
        room = self.capacity - self.payload
        if room <= 0.0:
            return 0.0, None
        t = self.terrain
        c = self.config
        p0 = self._prev_tip if self._prev_tip is not None else tip
        dist = float(np.hypot(*(tip[:2] - p0[:2])))
        ns = int(min(c.max_sweep_samples, math.ceil(dist / (0.5 * t.cell)) + 1))
        s = np.linspace(0.0, 1.0, ns)[:, None]
        path = p0[None, :] * (1.0 - s) + tip[None, :] * s  # (ns, 3)
        hw, hd = 0.5 * self.machine.bucket_width, 0.5 * c.edge_depth
        w = self._window_of(path[:, 0], path[:, 1], math.hypot(hw, hd))
        if w is None:
            return 0.0, None
        r0, r1, c0, c1 = w
        hsub = t.height[r0:r1, c0:c1]
        if path[:, 2].min() >= hsub.max():
            return 0.0, None  # fast path: the edge is above the ground
        cs, sn = math.cos(heading), math.sin(heading)
        dx = t.x[c0:c1][None, None, :] - path[:, 0, None, None]  # (ns, 1, nc)
        dy = t.y[r0:r1][None, :, None] - path[:, 1, None, None]  # (ns, nr, 1)
        u = cs * dx + sn * dy
        v = -sn * dx + cs * dy
        inside = (np.abs(u) <= hd) & (np.abs(v) <= hw)  # (ns, nr, nc)
        zc = np.where(inside, path[:, 2, None, None], np.inf).min(axis=0)  # edge height per cell
        depth = hsub - np.maximum(zc, t.floor[r0:r1, c0:c1])
        depth = np.where(depth > 0.0, depth, 0.0)
        total = float(depth.sum()) * t.cell_area
        if total <= 0.0:
            return 0.0, None
        if total > room:
            depth *= room / total
        hsub -= depth
        cut = float(depth.sum()) * t.cell_area
        self.payload += cut
        return cut, w

    def _deposit(self, center: np.ndarray, heading: float, amount: float) -> Window:
        t = self.terrain
        fl, fw = self.config.pour_footprint
        r = 0.5 * math.hypot(fl, fw)
        center = np.clip(center, t.x[0], t.x[-1])
        w = self._window_of(center[:1], center[1:], r)
        r0, r1, c0, c1 = w
        cs, sn = math.cos(heading), math.sin(heading)
        dx = t.x[c0:c1][None, :] - center[0]
        dy = t.y[r0:r1][:, None] - center[1]
        inside = (np.abs(cs * dx + sn * dy) <= 0.5 * fl) & (np.abs(-sn * dx + cs * dy) <= 0.5 * fw)
        if not inside.any():  # footprint smaller than a cell: the nearest cell
            iy, ix, _ = t.cell_index(center[0], center[1])
            inside = np.zeros_like(inside)
            inside[int(iy) - r0, int(ix) - c0] = True
        dh = amount / (int(inside.sum()) * t.cell_area)
        t.height[r0:r1, c0:c1] += np.where(inside, dh, 0.0)
        return w

    # --- angle of repose ------------------------------------------------------------------------------------
    def _settle_all(self, max_iterations: int = 400) -> None:
        n = self.terrain.n
        self._pending = (0, n, 0, n)
        for _ in range(max(1, max_iterations // max(1, self.config.relax_iterations))):
            if self._pending is None:
                break
            self._relax(max(1, self.config.relax_iterations))

    def relax(self, iterations: int | None = None) -> Window | None:
        """Run relaxation iterations now (default: the configured number); returns the cells changed."""
        return self._relax(self.config.relax_iterations if iterations is None else iterations)

    def _relax(self, iterations: int) -> Window | None:
        if self._pending is None or iterations <= 0:
            return None
        t = self.terrain
        w = self._grow(self._pending, 2)
        r0, r1, c0, c1 = w
        h = t.height[r0:r1, c0:c1]
        f = t.floor[r0:r1, c0:c1]
        for _ in range(iterations):
            self._relax_once(h, f)
        # check one cell beyond the window: soil cannot leave it within this call, so its rim may be steep
        cw = self._grow(w, 1)
        self._pending = self._unsettled(t.height[cw[0]:cw[1], cw[2]:cw[3]], t.floor[cw[0]:cw[1], cw[2]:cw[3]], cw)
        t.revision += 1
        return w

    def _relax_once(self, h: np.ndarray, floor: np.ndarray) -> None:
        """One relaxation sweep over window ``h`` (in place) through the 4 neighbour directions.

        Each cell can give at most 1/8 of its loose soil per neighbour pair and sweep (it has 8 neighbours), so no
        cell sinks below the hard floor; every transfer subtracts and adds the same amount.
        """
        rate = self.config.relax_rate
        cap = np.maximum(h - floor, 0.0)
        cap *= 0.125
        for a, b, thr in self._pairs:
            d = h[a] - h[b]  # > 0: a is higher, soil flows a -> b
            fl = d - np.clip(d, -thr, thr)
            fl *= rate
            np.clip(fl, -cap[b], cap[a], out=fl)
            h[a] -= fl
            h[b] += fl

    def _unsettled(self, h: np.ndarray, floor: np.ndarray, w: Window) -> Window | None:
        """Window (grid indices) of cells still steeper than the repose angle with loose soil to give."""
        tol = self.config.settle_tolerance
        loose = (h - floor) > 1e-9
        bad = np.zeros(h.shape, dtype=bool)
        for axis in (0, 1):
            d = np.diff(h, axis=axis)  # h[i+1] - h[i]
            lo = [slice(None)] * 2
            hi = [slice(None)] * 2
            lo[axis] = slice(None, -1)
            hi[axis] = slice(1, None)
            lo, hi = tuple(lo), tuple(hi)
            up = (d > self._t + tol) & loose[hi]  # the higher cell (i+1) can give
            dn = (-d > self._t + tol) & loose[lo]
            m = up | dn
            bad[lo] |= m
            bad[hi] |= m
        if not bad.any():
            return None
        rows = np.nonzero(bad.any(axis=1))[0]
        cols = np.nonzero(bad.any(axis=0))[0]
        return self._grow((w[0] + int(rows[0]), w[0] + int(rows[-1]) + 1,
                           w[2] + int(cols[0]), w[2] + int(cols[-1]) + 1), 1)
