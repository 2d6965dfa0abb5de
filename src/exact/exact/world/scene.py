"""Solids of the visible scene: the arm (boom, stick, bucket, soil in the bucket) and the traffic cone."""

from __future__ import annotations

import math

import numpy as np

from exact.machine.kinematics import forward_kinematics
from exact.machine.params import ExcavatorParams
from exact.world.geometry import Solid, frustum, prism
from exact.world.terrain import ConeConfig

ARM_COLOR = (235, 180, 20)  # construction-machine yellow (RGB)
BUCKET_COLOR = (150, 120, 40)
SOIL_COLOR = (110, 80, 55)
CONE_COLOR = (255, 100, 0)


def _link(name: str, a: np.ndarray, b: np.ndarray, lateral: np.ndarray, section: tuple[float, ...],
          color: tuple[int, int, int], overhang: float = 0.15) -> Solid:
    length = float(np.linalg.norm(b - a))
    ea = (b - a) / max(length, 1e-9)
    eb = np.cross(ea, lateral)  # in the arm plane, 90 deg counter-clockwise from ea (upwards for a level link)
    w, h = section
    prof = np.array([[-overhang, -0.5 * h], [length + overhang, -0.5 * h],
                     [length + overhang, 0.5 * h], [-overhang, 0.5 * h]])
    return prism(name, prof, a, ea, eb, lateral, w, color)


def arm_solids(params: ExcavatorParams, q: np.ndarray | list | tuple, payload: float = 0.0) -> list[Solid]:
    """Boom, stick, bucket (and ``soil`` heaped in it when ``payload`` [m^3] > 0) at joints ``q`` (4,)."""
    q = np.asarray(q, dtype=np.float64)
    pts = forward_kinematics(params, q)
    sw = float(q[0])
    heading = np.array([math.cos(sw), math.sin(sw), 0.0])
    lateral = np.array([-math.sin(sw), math.cos(sw), 0.0])
    solids = [
        _link('boom', pts[1], pts[2], lateral, params.boom_section, ARM_COLOR),
        _link('stick', pts[2], pts[3], lateral, params.stick_section, ARM_COLOR, overhang=0.35),
    ]
    phi = float(q[1] - q[2] - q[3])
    ea = math.cos(phi) * heading + np.array([0.0, 0.0, math.sin(phi)])
    eb = -math.sin(phi) * heading + np.array([0.0, 0.0, math.cos(phi)])  # towards the bucket's back
    solids.append(prism('bucket', np.array(params.bucket_profile), pts[3], ea, eb, lateral, params.bucket_width,
                        BUCKET_COLOR))
    fill = min(max(payload / params.bucket_capacity, 0.0), 1.5)
    if fill > 0.02:
        length = params.bucket_length
        heap = np.array([[0.1 * length, 0.0], [0.5 * length, -0.35 * fill], [0.9 * length, 0.0]])
        solids.append(prism('soil', heap, pts[3], ea, eb, lateral, 0.9 * params.bucket_width, SOIL_COLOR))
    return solids


def cone_solid(cone: ConeConfig, ground_z: float) -> Solid:
    """The traffic cone standing at height ``ground_z`` [m]."""
    return frustum('cone', np.array([cone.x, cone.y, ground_z]), cone.height, cone.base_radius, cone.top_radius,
                   CONE_COLOR, sides=10)
