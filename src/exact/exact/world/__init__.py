"""ExACT core: the simulated world (terrain, soil, scene) and its sensors (camera, LiDAR, elevation maps).

Modules: ``zones`` (oriented boxes), ``terrain`` (height grid, dig/dump zones, cone), ``soil`` (dig, carry,
dump, angle of repose; volume-conserving), ``geometry``/``scene`` (convex solids of arm and cone), ``camera``
(front camera image), ``lidar`` (point cloud), ``elevation`` (zone elevation maps from any point cloud) and
``worksite`` (everything together plus the parameter files). Frames are documented in
:mod:`exact.machine.kinematics`.
"""

from exact.world.camera import Camera, CameraConfig
from exact.world.elevation import (
    ElevationGrid,
    ElevationMapConfig,
    ElevationMapper,
    elevation_grid,
    fill_holes,
    render_elevation,
    transform_points,
)
from exact.world.lidar import Lidar, LidarConfig, LidarScan
from exact.world.soil import SoilConfig, SoilModel, SoilStep
from exact.world.terrain import ConeConfig, Terrain, TerrainConfig
from exact.world.worksite import (
    Observation,
    Sensors,
    SensorsConfig,
    Worksite,
    WorksiteConfig,
    load_sensors_config,
    load_worksite_config,
)
from exact.world.zones import ZoneBox

__all__ = [
    'Camera', 'CameraConfig', 'ConeConfig', 'ElevationGrid', 'ElevationMapConfig', 'ElevationMapper', 'Lidar',
    'LidarConfig', 'LidarScan', 'Observation', 'Sensors', 'SensorsConfig', 'SoilConfig', 'SoilModel', 'SoilStep',
    'Terrain', 'TerrainConfig', 'Worksite', 'WorksiteConfig', 'ZoneBox', 'elevation_grid', 'fill_holes',
    'load_sensors_config', 'load_worksite_config', 'render_elevation', 'transform_points',
]
