"""The virtual excavator: kinematics + valve model + terrain/soil + sensors, stepped at the control rate.

One :class:`VirtualExcavator` is the stand-in for the real machine. Each control step it takes a valve command
[counts], runs it through the valve model (``exact.hydraulics``, the realistic plant by default), integrates the
joints (clamped to the joint limits), lets the bucket interact with the soil (``exact.world.soil``; the payload
feeds back into the valve model's payload effect) and advances time. Sensors are read on demand: joint encoders
with the plant's sensor noise, the front camera, the LiDAR and the dig/dump elevation crops.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exact.constants import CONTROL_PERIOD_S, NEUTRAL, VALVE_MAX, VALVE_MIN
from exact.hydraulics import DEFAULT_PLANT, ValveModel, load_model, load_plant
from exact.machine import kinematics
from exact.machine.params import ExcavatorParams, load_excavator
from exact.sim.oil import DEFAULT_FLOW, OilConfig, OilTemperatureModel
from exact.world.worksite import (
    Observation,
    Sensors,
    SensorsConfig,
    Worksite,
    load_sensors_config,
    load_worksite_config,
)


@dataclass(frozen=True)
class SimConfig:
    """Configuration of the virtual excavator.

    Attributes:
        plant: valve model: a plant name in ``params/plants`` ('realistic', 'paper_linear') or a YAML path.
        machine: excavator parameter file (None: ``params/machine/excavator_21t.yaml``).
        worksite: terrain, zones, cone and soil file (None: ``params/machine/worksite.yaml``).
        sensors: camera, LiDAR and elevation-map file (None: ``params/machine/sensors.yaml``).
        dt: control period [s] (the plant's dt must match).
        resolution: (height, width) of the camera and elevation images [px]; overrides the sensors file.
        seed: seed of the LiDAR range noise.
        lidar_beams: (channels, azimuth samples) overriding the sensors file (None: keep it); fewer beams make
            coarser elevation maps but faster simulation (tests, quick data).
        oil: The hydraulic oil's heat balance (``exact.sim.oil``); the default keeps a warm machine at its 50 degC
            thermostat, where the realistic plant's gains are exactly those of its file.
    """

    plant: str = DEFAULT_PLANT
    machine: str | None = None
    worksite: str | None = None
    sensors: str | None = None
    dt: float = CONTROL_PERIOD_S
    resolution: tuple[int, ...] = (480, 640)
    seed: int = 0
    lidar_beams: tuple[int, ...] | None = None
    oil: OilConfig = OilConfig()

    def __post_init__(self) -> None:
        if not self.dt > 0:
            raise ValueError(f'dt must be > 0 [s], got {self.dt}')
        if len(self.resolution) != 2:
            raise ValueError(f'resolution must be (height, width), got {self.resolution}')
        h, w = self.resolution
        if h < 8 or w < 8:
            raise ValueError(f'resolution must be at least 8x8, got {h}x{w}')


def sensors_config(config: SimConfig) -> SensorsConfig:
    """The sensors file of ``config`` with camera and elevation images at ``config.resolution``."""
    sc = load_sensors_config(config.sensors)
    h, w = config.resolution
    return dataclasses.replace(
        sc, camera=dataclasses.replace(sc.camera, height=h, width=w),
        lidar=dataclasses.replace(sc.lidar, seed=config.seed, **({} if config.lidar_beams is None else dict(
            channels=int(config.lidar_beams[0]), azimuth_samples=int(config.lidar_beams[1])))),
        elevation=dataclasses.replace(sc.elevation, image_height=h, image_width=w))


def resolve_plant(plant: str | Path | ValveModel) -> ValveModel:
    """A ValveModel from a model, a plant name ('realistic') or a YAML file path."""
    if isinstance(plant, ValveModel):
        return plant
    p = Path(plant)
    if p.suffix in ('.yaml', '.yml') or p.exists():
        return load_model(p)
    return load_plant(str(plant))


def _plant_flow(plant: ValveModel) -> tuple[float, ...]:
    """Flow per rad/s of each joint [L/min per rad/s]: the plant's flow sharing where it has one, else the default."""
    for e in plant.effects:
        if type(e).type_name == 'flow_sharing':
            return tuple(float(v) if m else d for v, m, d in zip(e.p.lpm_per_rad_s, e.mask, DEFAULT_FLOW))
    return DEFAULT_FLOW


@dataclass
class StepInfo:
    """What one :meth:`VirtualExcavator.step` did."""

    valve: np.ndarray  #: the command applied (4,) [counts] (after range clamping)
    qdot: np.ndarray  #: joint velocities (4,) [rad/s] (zero where a joint limit stopped the joint)
    at_limit: np.ndarray  #: (4,) bool: the joint hit a limit this step
    cut: float  #: soil dug this step [m^3]
    poured: float  #: soil poured this step [m^3]


class VirtualExcavator:
    """A simulated 21.5 t excavator. State: ``q`` (true joints [rad]), ``payload`` [m^3], ``t`` [s],
    ``oil_temperature`` [degC] (fed to the plant as the signal of the same name)."""

    def __init__(self, config: SimConfig | None = None, plant: ValveModel | str | None = None,
                 machine: ExcavatorParams | None = None) -> None:
        self.config = config if config is not None else SimConfig()
        c = self.config
        self.machine = machine if machine is not None else load_excavator(c.machine)
        self.plant = resolve_plant(plant if plant is not None else c.plant)
        if abs(self.plant.dt - c.dt) > 1e-12:
            self.plant = self.plant.with_dt(c.dt)
        self.site = Worksite(self.machine, load_worksite_config(c.worksite))
        self.terrain = self.site.terrain
        self.soil = self.site.soil
        self.qmin = np.asarray(self.machine.joint_min, dtype=np.float64)
        self.qmax = np.asarray(self.machine.joint_max, dtype=np.float64)
        self._sensors = None
        self.oil = OilTemperatureModel(c.oil, _plant_flow(self.plant))
        self.reset(np.asarray(self.machine.rest_pose, dtype=np.float64))

    # ------------------------------------------------------------------ state
    def reset(self, q0: np.ndarray | None = None, payload: float = 0.0, t0: float = 0.0,
              reset_terrain: bool = True, seed: int | None = None, oil_temperature: float | None = None) -> None:
        """Start an episode at joints ``q0`` [rad] (clipped to the limits), time ``t0`` [s].

        ``seed``: restart the sensor noise (joint encoders, LiDAR range) from it, so episodes differ; None keeps
        the configured seeds. ``oil_temperature``: the oil's start temperature [degC] (None: ``config.oil.start_c``).
        """
        if reset_terrain:
            self.site.reset()
        q0 = np.asarray(self.machine.rest_pose if q0 is None else q0, dtype=np.float64)
        self.q = kinematics.clip_to_limits(self.machine, q0)
        self.qdot = np.zeros(4)
        self.t = float(t0)
        self.oil.reset(oil_temperature)
        self.plant.reset()
        if seed is not None:
            for e in self.plant.effects:
                if hasattr(e, 'reseed'):
                    e.reseed(seed)
            if self._sensors is not None:
                self._sensors.lidar.reset(seed)
            self._noise_seed = seed
        self.soil.reset(payload)
        self.last_valve = np.full(4, float(NEUTRAL))
        self.initial_volume = self.soil.total_volume()

    @property
    def oil_temperature(self) -> float:
        """Hydraulic oil temperature [degC] (what the plant's oil-temperature effect sees this step)."""
        return self.oil.temperature

    @property
    def payload(self) -> float:
        """Soil in the bucket [m^3]."""
        return self.soil.payload

    def tip(self) -> np.ndarray:
        """Bucket-tip position (3,) [m] in the world frame."""
        return kinematics.bucket_tip(self.machine, self.q)

    def step(self, valve: np.ndarray) -> StepInfo:
        """Apply one valve command (4,) [counts] for one control period."""
        v = np.asarray(valve, dtype=np.float64).reshape(4)
        if not np.all(np.isfinite(v)):
            raise ValueError(f'valve command must be finite, got {v.tolist()}')
        v = np.clip(v, VALVE_MIN, VALVE_MAX)
        qdot = self.plant.step(v, self.q, self.payload, {'oil_temperature': self.oil.temperature})
        q_new = self.q + self.config.dt * qdot
        clipped = np.clip(q_new, self.qmin, self.qmax)
        at_limit = clipped != q_new
        qdot = np.where(at_limit, (clipped - self.q) / self.config.dt, qdot)
        self.oil.step(qdot, self.config.dt)
        self.q = clipped
        self.qdot = qdot
        soil = self.soil.step(self.q, self.config.dt)
        self.t += self.config.dt
        self.last_valve = v
        return StepInfo(valve=v, qdot=qdot, at_limit=at_limit, cut=soil.cut, poured=soil.poured)

    # ------------------------------------------------------------------ sensors
    def measure_joints(self) -> np.ndarray:
        """Joint encoders/inclinometers: true joints + the plant's sensor noise (4,) [rad]."""
        return self.plant.measure(self.q)

    @property
    def sensors(self) -> Sensors:
        """The rendering sensors (camera, LiDAR, elevation maps) at the configured resolution, built on first use."""
        if self._sensors is None:
            self._sensors = Sensors(self.machine, self.site, sensors_config(self.config))
            if getattr(self, '_noise_seed', None) is not None:
                self._sensors.lidar.reset(self._noise_seed)
        return self._sensors

    def observe(self, camera: bool = True, lidar: bool = True) -> Observation:
        """Camera image, LiDAR scan and dig/dump elevation images of the current state."""
        return self.sensors.observe(self.q, self.payload, camera=camera, lidar=lidar)

    # ------------------------------------------------------------------ bookkeeping
    def dumped_volume(self) -> float:
        """Soil above the original surface inside the dump zone [m^3]."""
        return float(self.terrain.added_volume(self.terrain.dump_zone))

    def volume_error(self) -> float:
        """Relative change of terrain volume + payload since reset (conservation check)."""
        return abs(self.soil.total_volume() - self.initial_volume) / max(1e-9, abs(self.initial_volume))
