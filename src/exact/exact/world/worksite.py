"""The simulated work site in one object, and the parameter files of the world and its sensors.

``params/machine/worksite.yaml`` -> :class:`WorksiteConfig` (terrain, zones, cone, soil) and
``params/machine/sensors.yaml`` -> :class:`SensorsConfig` (camera, LiDAR, elevation maps).

Typical simulation loop (one step every ``dt`` = 0.1 s)::

    machine = load_excavator()
    site = Worksite(machine, load_worksite_config())
    sensors = Sensors(machine, site, load_sensors_config())
    for each step:
        q = ...                                     # joints from the hydraulics (4,) [rad]
        soil = site.step(q, dt)                     # dig / carry / dump; soil.payload feeds the hydraulics
        obs = sensors.observe(q, site.soil.payload)  # camera, LiDAR points, dig/dump elevation images
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exact.config import load_dataclass
from exact.machine.params import ExcavatorParams, params_dir
from exact.world.camera import Camera, CameraConfig
from exact.world.elevation import ElevationMapConfig, ElevationMapper
from exact.world.lidar import Lidar, LidarConfig, LidarScan
from exact.world.soil import SoilConfig, SoilModel, SoilStep
from exact.world.terrain import Terrain, TerrainConfig
from exact.world.zones import ZoneBox

DEFAULT_WORKSITE_FILE = 'machine/worksite.yaml'
DEFAULT_SENSORS_FILE = 'machine/sensors.yaml'


@dataclass(frozen=True)
class WorksiteConfig:
    """Terrain (grid, zones, cone) and soil behaviour."""

    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    soil: SoilConfig = field(default_factory=SoilConfig)


@dataclass(frozen=True)
class SensorsConfig:
    """Camera, LiDAR and elevation-map settings (mount poses are in the machine's parameters)."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    elevation: ElevationMapConfig = field(default_factory=ElevationMapConfig)


def load_worksite_config(path: str | Path | None = None) -> WorksiteConfig:
    """Load :class:`WorksiteConfig` (default ``params/machine/worksite.yaml``)."""
    return load_dataclass(WorksiteConfig, path if path is not None else params_dir() / DEFAULT_WORKSITE_FILE)


def load_sensors_config(path: str | Path | None = None) -> SensorsConfig:
    """Load :class:`SensorsConfig` (default ``params/machine/sensors.yaml``)."""
    return load_dataclass(SensorsConfig, path if path is not None else params_dir() / DEFAULT_SENSORS_FILE)


class Worksite:
    """Terrain plus soil model; ``step(q, dt)`` once per simulation step."""

    def __init__(self, machine: ExcavatorParams, config: WorksiteConfig | None = None) -> None:
        self.machine = machine
        self.config = config if config is not None else WorksiteConfig()
        self.terrain = Terrain(self.config.terrain)
        self.soil = SoilModel(self.terrain, machine, self.config.soil)

    @property
    def zones(self) -> dict[str, ZoneBox]:
        """{'dig': ZoneBox, 'dump': ZoneBox} in world coordinates."""
        return {'dig': self.terrain.dig_zone, 'dump': self.terrain.dump_zone}

    def step(self, q: np.ndarray | list | tuple, dt: float) -> SoilStep:
        """Soil interaction for joints ``q`` (4,) [rad] over ``dt`` [s] (see :class:`SoilModel`)."""
        return self.soil.step(q, dt)

    def reset(self) -> None:
        """Original terrain, empty bucket."""
        self.terrain.reset()
        self.soil.reset()

    def dumped_volume(self) -> float:
        """Soil above the original surface in the dump zone [m^3]."""
        return self.terrain.added_volume(self.terrain.dump_zone)

    def dug_volume(self) -> float:
        """Soil missing below the original surface in the dig zone [m^3]."""
        return self.terrain.removed_volume(self.terrain.dig_zone)


@dataclass(frozen=True)
class Observation:
    """What the sensors give for one step."""

    camera: np.ndarray  #: (H, W, 3) uint8 RGB front camera
    lidar: LidarScan  #: points in the LiDAR frame + world_T_lidar
    elevation: dict[str, np.ndarray]  #: {'dig': (H, W, 3) uint8 RGB, 'dump': ...}


class Sensors:
    """Front camera, LiDAR and the zone elevation maps of a :class:`Worksite`."""

    def __init__(self, machine: ExcavatorParams, site: Worksite, config: SensorsConfig | None = None) -> None:
        self.config = config if config is not None else SensorsConfig()
        self.site = site
        self.camera = Camera(machine, self.config.camera)
        self.lidar = Lidar(machine, self.config.lidar)
        self.mapper = ElevationMapper(site.zones, self.config.elevation)

    def observe(self, q: np.ndarray | list | tuple, payload: float = 0.0, camera: bool = True,
                lidar: bool = True) -> Observation:
        """Render the camera and scan the LiDAR (skip either with False: empty arrays instead)."""
        t = self.site.terrain
        img = self.camera.render(t, q, payload) if camera else np.zeros((0, 0, 3), np.uint8)
        if lidar:
            scan = self.lidar.scan(t, q, payload=payload)
            maps = self.mapper.images(scan.world_points())
        else:
            scan = LidarScan(np.zeros((0, 3), np.float32), np.zeros(0, np.int16), self.lidar.pose(float(q[0])))
            maps = {}
        return Observation(camera=img, lidar=scan, elevation=maps)
