"""The simulated excavator behind the interfaces of the real one: commands in, joints and sensor frames out.

:class:`SimulatedMachine` wraps a :class:`exact.sim.excavator.VirtualExcavator` (the stepping itself) with what
the ``sim_excavator`` node needs and nothing ROS: the command held between steps (valve counts, or joint targets
turned into valve counts by :class:`exact.control.servo.JointTracker`), a command timeout that falls back to
neutral, the measured joints of each step (read once per step: the encoders' noise is drawn once), and the sensor
frames of the current state, either rendered by the virtual excavator or replayed from a recorded episode
(:class:`exact.io.replay.ReplaySensors`: frame ``k`` of the bag at step ``k``, the paper's offline pretesting).

Step semantics (as in :func:`exact.sim.episode.run_episode`): the observation of state ``k`` is read, the command
decided from it is applied for one period by :meth:`SimulatedMachine.step`, which yields state ``k + 1``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exact.constants import JOINT_NAMES, NEUTRAL, VALVE_MAX, VALVE_MIN
from exact.control.servo import JointTracker, ValveMap
from exact.hydraulics import DEFAULT_PLANT
from exact.io.rawbag import RawMessage
from exact.io.replay import DEFAULT_TOPICS, ReplaySensors
from exact.sim.excavator import SimConfig, StepInfo, VirtualExcavator

COMMANDS = ('valve', 'joint_target')
SENSOR_MODES = ('none', 'render', 'replay')


@dataclass(frozen=True)
class SimMachineConfig:
    """Configuration of :class:`SimulatedMachine`.

    Attributes:
        valve_model: valve model: a plant name in ``params/plants`` ('realistic', the default of every simulator
            here; 'paper_linear': ExACT Eq. 1 only) or a valve-model YAML file (e.g. one the workbench fitted).
        command: 'valve' (commands are valve counts) or 'joint_target' (joint positions [rad], tracked).
        command_timeout_s: a command older than this since it was submitted gives neutral valves [s]; 0: held
            until the next one.
        initial_joints: start joints (4,) [rad]; empty: the replay bag's first joint state in replay mode, else
            the machine's rest pose. Must lie within the joint limits.
        sensors: 'none' (joints only), 'render' (camera, LiDAR, elevation maps of the virtual excavator) or
            'replay' (frames of ``replay_bag``).
        replay_bag: recorded episode whose sensor frames are replayed (sensors = 'replay').
        replay_topics: topics replayed from it.
        replay_tolerance_s: largest stamp distance of a replayed frame from its step [s].
        resolution: (height, width) of rendered camera and elevation images [px].
        lidar_beams: (channels, azimuth samples) of the rendered LiDAR; empty: ``params/machine/sensors.yaml``.
        lidar_every: rendered point clouds are given every this many steps (0: never).
        elevation: render the dig/dump elevation images (from a LiDAR scan every step); False leaves them to
            ``elevation_map_cropper``.
        seed: seed of the sensor noise.
    """

    valve_model: str = DEFAULT_PLANT
    command: str = 'valve'
    command_timeout_s: float = 0.5
    initial_joints: tuple[float, ...] = ()
    sensors: str = 'none'
    replay_bag: str = ''
    replay_topics: tuple[str, ...] = DEFAULT_TOPICS
    replay_tolerance_s: float = 0.05
    resolution: tuple[int, ...] = (480, 640)
    lidar_beams: tuple[int, ...] = ()
    lidar_every: int = 1
    elevation: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.valve_model:
            raise ValueError("valve_model: give a plant name ('paper_linear') or a valve-model YAML file")
        if self.command not in COMMANDS:
            raise ValueError(f'command: {self.command!r} is not one of {list(COMMANDS)}')
        if not self.command_timeout_s >= 0:
            raise ValueError(f'command_timeout_s: must be >= 0 [s], got {self.command_timeout_s}')
        if len(self.initial_joints) not in (0, 4) or not np.all(np.isfinite(self.initial_joints)):
            raise ValueError(f'initial_joints: need 4 finite values [rad] {list(JOINT_NAMES)} or none, got '
                             f'{list(self.initial_joints)}')
        if self.sensors not in SENSOR_MODES:
            raise ValueError(f'sensors: {self.sensors!r} is not one of {list(SENSOR_MODES)}')
        if (self.sensors == 'replay') != bool(self.replay_bag):
            raise ValueError(f"replay_bag: needed exactly when sensors = 'replay' (sensors = {self.sensors!r}, "
                             f'replay_bag = {self.replay_bag!r})')
        if self.sensors == 'replay' and not self.replay_topics:
            raise ValueError('replay_topics: at least one topic to replay')
        if not self.replay_tolerance_s > 0:
            raise ValueError(f'replay_tolerance_s: must be > 0 [s], got {self.replay_tolerance_s}')
        if len(self.resolution) != 2 or min(self.resolution) < 8:
            raise ValueError(f'resolution: need (height, width) >= 8 [px], got {list(self.resolution)}')
        if len(self.lidar_beams) not in (0, 2) or (self.lidar_beams and min(self.lidar_beams) < 1):
            raise ValueError(f'lidar_beams: need (channels, azimuth samples) >= 1 or none, got '
                             f'{list(self.lidar_beams)}')
        if self.lidar_every < 0:
            raise ValueError(f'lidar_every: must be >= 0 [steps], got {self.lidar_every}')


@dataclass
class SensorFrames:
    """Sensor data of one state: rendered arrays or replayed raw messages (the others empty)."""

    camera: np.ndarray | None = None  #: (H, W, 3) uint8 RGB front camera
    points: np.ndarray | None = None  #: (N, 3) float32 LiDAR points in the LiDAR frame [m]
    world_T_lidar: np.ndarray | None = None  #: (4, 4) pose of the LiDAR for ``points``
    elevation: dict[str, np.ndarray] = field(default_factory=dict)  #: {'dig', 'dump'}: (H, W, 3) uint8 RGB
    replayed: dict[str, RawMessage] = field(default_factory=dict)  #: topic -> recorded frame


class SimulatedMachine:
    """The virtual excavator driven by held commands; see the module docstring.

    Attributes:
        sim: the :class:`VirtualExcavator` (state ``q``, time ``t``).
        step_index: steps taken since the start.
        measured: (4,) joints measured at the current state [rad].
        replay: the replay source (sensors = 'replay'), else None.
        timeouts: steps that fell back to neutral because the command was older than ``command_timeout_s``.
    """

    def __init__(self, config: SimMachineConfig | None = None) -> None:
        self.config = c = config if config is not None else SimMachineConfig()
        beams = tuple(int(b) for b in c.lidar_beams) or None
        self.sim = VirtualExcavator(SimConfig(plant=c.valve_model, resolution=tuple(c.resolution), seed=c.seed,
                                              lidar_beams=beams))
        self.replay = (ReplaySensors(c.replay_bag, c.replay_topics, c.replay_tolerance_s)
                       if c.sensors == 'replay' else None)
        if c.initial_joints:
            q0 = np.asarray(c.initial_joints, dtype=np.float64)
        elif self.replay is not None:
            q0 = self.replay.first_joints
        else:
            q0 = np.asarray(self.sim.machine.rest_pose, dtype=np.float64)
        lo, hi = self.sim.qmin, self.sim.qmax
        if np.any(q0 < lo) or np.any(q0 > hi):
            raise ValueError(f'initial_joints: {q0.tolist()} [rad] outside the joint limits {lo.tolist()} .. '
                             f'{hi.tolist()}')
        self.sim.reset(q0, seed=c.seed)
        self.tracker = (JointTracker(ValveMap.probe(self.sim.plant), dt=self.sim.config.dt)
                        if c.command == 'joint_target' else None)
        self.step_index = 0
        self.timeouts = 0
        self.measured = self.sim.measure_joints()
        self._command: np.ndarray | None = None
        self._command_time = 0.0

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.sim.config.dt

    def submit(self, values: np.ndarray, now: float) -> None:
        """Hold a new command from ``now`` [s]: valve counts (4,) [0, 16380] or a joint target (4,) [rad]."""
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        if v.shape != (4,) or not np.all(np.isfinite(v)):
            raise ValueError(f'{self.config.command} command: need 4 finite values, got {values!r}')
        if self.config.command == 'valve' and (v.min() < VALVE_MIN or v.max() > VALVE_MAX):
            raise ValueError(f'valve command {v.tolist()} outside [{VALVE_MIN}, {VALVE_MAX}] [counts]')
        self._command = v
        self._command_time = float(now)

    def valve_command(self, now: float) -> np.ndarray:
        """Valve counts (4,) to apply at ``now`` [s]: the held command (tracked for joint targets), or neutral."""
        c = self.config
        stale = c.command_timeout_s > 0 and now - self._command_time > c.command_timeout_s
        if self._command is None or stale:
            if self._command is not None:
                self.timeouts += 1
            if self.tracker is not None:
                self.tracker.reset()
            return np.full(4, float(NEUTRAL))
        if self.tracker is not None:
            return self.tracker.command(self._command, self.measured)
        return self._command.copy()

    def step(self, now: float) -> StepInfo:
        """Apply :meth:`valve_command` for one period and measure the new state."""
        info = self.sim.step(self.valve_command(now))
        self.step_index += 1
        self.measured = self.sim.measure_joints()
        return info

    @property
    def replay_done(self) -> bool:
        """The replay bag has no frames beyond this step (its last frames repeat)."""
        return self.replay is not None and self.step_index >= self.replay.steps - 1

    def sensors(self) -> SensorFrames:
        """Sensor frames of the current state (empty with sensors = 'none')."""
        c = self.config
        if c.sensors == 'replay':
            return SensorFrames(replayed=self.replay.frames(self.step_index))
        if c.sensors == 'none':
            return SensorFrames()
        want_points = c.lidar_every > 0 and self.step_index % c.lidar_every == 0
        obs = self.sim.observe(camera=True, lidar=c.elevation or want_points)
        return SensorFrames(camera=obs.camera,
                            points=obs.lidar.points if want_points else None,
                            world_T_lidar=obs.lidar.world_T_lidar if want_points else None,
                            elevation=obs.elevation if c.elevation else {})
