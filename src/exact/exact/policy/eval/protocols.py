"""The two evaluation protocols of a policy: the paper's offline pretest and the closed loop in the simulator.

Offline (the ExACT paper's protocol, on the held-out bag): the first joint positions come from the bag; every
later position is integrated from the policy's own actions, while the camera and elevation maps are replayed
from the recording. For valve actions the next joints are ``q + dt * model.step(valve, q, 0)`` with a valve
model (the paper's linear Eq. 1, ``params/plants/paper_linear.yaml``, by default; a fitted model file
otherwise), the valve command clamped to [VALVE_MIN, VALVE_MAX] first as the safety layer would; the payload is
taken as 0 (a replayed bag has no payload signal). For joint-target actions (dig_dump_return) the predicted
target IS the next joint position (the tracking controller is assumed perfect over one 0.1 s step). No joint
moves past the machine's joint limits (a recorded start just outside one, by sensor noise, is kept). The same
integration of the *demonstrated* actions gives the reference trajectory: the error the protocol itself makes
(valve model vs the plant that recorded the bag).

Closed loop (``ClosedLoop``): the policy drives the virtual excavator (realistic plant by default) from start
states drawn by the task's scripted operator with seeds ``seed_base + i`` (default 1_000_000 + i; the
generator of training data, ``exact.sim.generate``, uses ``SeedSequence(seed).spawn(n)`` seeds, and
``evaluate`` additionally checks the data's ``generate.json`` for collisions). The start sequence is exactly
``exact.sim.episode.run_episode``'s: ``rng = default_rng(seed)``, ``q0 = operator.start_pose(rng)``,
``sim.reset(q0, seed=rng.integers(2**31))``, so the scripted operator can be run from the very same states as a
reference. Each step: measured joints (with the plant's sensor noise) and rendered images at the render
resolution (camera passed through the same JPEG encoding as the bags; elevation maps from a LiDAR scan every
step) go to the policy; a valve action is clamped and applied, a joint target goes through
``JointTracker(ValveMap.probe(plant))`` exactly as the scripted operator's targets do.

Termination, the same for every policy and baseline: the episode ends at the step limit
(``exact.sim.episode.MAX_STEPS`` of the task unless overridden) or as soon as the machine, after having moved,
has stood still for ``still_s`` (2 s: every true joint speed below ``still_speed``, 0.005 rad/s, 3.5 cm/s at
7 m reach) -- a policy that has finished (or stalled) does not run on to the limit, and one that creeps on
just past the valves' dead zones (final positioning) has not stalled. The outcome is then judged by
``exact.operators.criteria.evaluate``, the scripted operators' criteria.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from tqdm import tqdm

from exact.constants import CONTROL_PERIOD_S, N_JOINTS, TASK_ACTION_MODE, VALVE_MAX, VALVE_MIN
from exact.control.servo import JointTracker
from exact.data import bagio
from exact.machine import kinematics
from exact.operators import criteria
from exact.operators.tasks import ScriptedOperator
from exact.sim.episode import MAX_STEPS, run_episode
from exact.sim.excavator import SimConfig, VirtualExcavator

#: Ends of a closed-loop episode.
REASONS: tuple[str, ...] = ('still', 'step_limit')


class Runner(Protocol):
    """What the protocols need of a policy (``exact.policy.inference.PolicyRunner`` fits)."""

    def reset(self) -> None: ...

    def step(self, joints: np.ndarray, images: Mapping[str, np.ndarray]) -> Any: ...


# ----------------------------------------------------------------------------------------------------------
# offline protocol


@dataclass
class OfflineResult:
    """The paper's protocol on one recorded episode.

    Attributes:
        t: (T,) time since the first step [s].
        demo_joints: (T, 4) recorded joints [rad].
        demo_actions: (T, A) recorded actions [counts] or [rad].
        joints: (T, 4) joints integrated from the policy's actions [rad]; joints[0] = demo_joints[0].
        actions: (T, A) the policy's executed actions (after ensembling, before clamping).
        reference_joints: (T, 4) the recorded actions integrated the same way [rad].
        step_s: (T,) wall time of each policy step [s] (pre-processing, model when queried, ensembling).
        queried: (T,) bool, the model ran at this step.
    """

    t: np.ndarray
    demo_joints: np.ndarray
    demo_actions: np.ndarray
    joints: np.ndarray
    actions: np.ndarray
    reference_joints: np.ndarray
    step_s: np.ndarray
    queried: np.ndarray


def next_joints(q: np.ndarray, action: np.ndarray, action_mode: str, valve_model: Any, machine: Any,
                dt: float) -> np.ndarray:
    """One step of the offline integration (see the module docstring): -> next joints (4,) [rad]."""
    q = np.asarray(q, dtype=np.float64)
    if action_mode == 'valve':
        valve = np.clip(np.asarray(action, dtype=np.float64), VALVE_MIN, VALVE_MAX)
        q_new = q + dt * valve_model.step(valve, q, 0.0)
    else:
        q_new = np.asarray(action, dtype=np.float64)
    # no joint moves past a limit; a recorded start just outside one (sensor noise) is not snapped onto it
    low = np.minimum(np.asarray(machine.joint_min, dtype=np.float64), q)
    high = np.maximum(np.asarray(machine.joint_max, dtype=np.float64), q)
    return np.clip(q_new, low, high)


def integrate(actions: np.ndarray, q0: np.ndarray, action_mode: str, valve_model: Any, machine: Any,
              dt: float = CONTROL_PERIOD_S) -> np.ndarray:
    """Joints (T, 4) from ``q0`` and a fixed action sequence (T, A) by ``next_joints`` (model reset first)."""
    if valve_model is not None:
        valve_model.reset()
    actions = np.asarray(actions, dtype=np.float64)
    q = np.empty((len(actions), N_JOINTS))
    q[0] = q0
    for t in range(len(actions) - 1):
        q[t + 1] = next_joints(q[t], actions[t], action_mode, valve_model, machine, dt)
    return q


def offline_protocol(runner: Runner, joints: np.ndarray, actions: np.ndarray, images: np.ndarray,
                     streams: tuple[str, ...], action_mode: str, valve_model: Any, machine: Any,
                     dt: float = CONTROL_PERIOD_S) -> OfflineResult:
    """Run the paper's protocol (module docstring) over one episode.

    Args:
        runner: The policy (reset here).
        joints: (T, 4) recorded joints [rad]; only joints[0] is fed to the policy.
        actions: (T, A) recorded actions (for the reference trajectory and the result).
        images: (T, N, H, W, 3) uint8 frames of ``streams``, replayed.
        streams: Stream names of the images' second axis.
        action_mode: 'valve' or 'joint'.
        valve_model: ``exact.hydraulics.ValveModel`` for valve actions (reset here); unused for joint actions.
        machine: Excavator parameters (joint limits).
        dt: Control period [s].
    """
    joints = np.asarray(joints, dtype=np.float64)
    steps = len(joints)
    if images.shape[0] != steps or len(actions) != steps:
        raise ValueError(f'offline_protocol: {steps} joint states, {len(actions)} actions, {images.shape[0]} frames')
    if action_mode == 'valve' and valve_model is None:
        raise ValueError('offline_protocol: valve actions need a valve model')
    reference = integrate(actions, joints[0], action_mode, valve_model, machine, dt)
    if valve_model is not None:
        valve_model.reset()
    runner.reset()
    q = np.empty((steps, N_JOINTS))
    q[0] = joints[0]
    predicted = np.empty((steps, np.asarray(actions).shape[1]))
    step_s = np.empty(steps)
    queried = np.zeros(steps, dtype=bool)
    for t in range(steps):
        frames = {name: images[t, n] for n, name in enumerate(streams)}
        start = time.perf_counter()
        out = runner.step(q[t], frames)
        step_s[t] = time.perf_counter() - start
        queried[t] = bool(getattr(runner, 'last_queried', True))
        predicted[t] = np.asarray(out[0], dtype=np.float64)
        if t + 1 < steps:
            q[t + 1] = next_joints(q[t], predicted[t], action_mode, valve_model, machine, dt)
    return OfflineResult(t=np.arange(steps) * dt, demo_joints=joints, demo_actions=np.asarray(actions, dtype=float),
                         joints=q, actions=predicted, reference_joints=reference, step_s=step_s, queried=queried)


# ----------------------------------------------------------------------------------------------------------
# closed loop


@dataclass(frozen=True)
class ClosedLoopConfig:
    """Closed-loop evaluation in the virtual excavator.

    Attributes:
        episodes: Start states (episodes) per policy; 0 skips the closed loop.
        seed_base: Episode i starts from ``default_rng(seed_base + i)`` (see the module docstring).
        plant: Valve model of the simulator: a plant name ('realistic', 'paper_linear') or a YAML path.
        render_resolution: (height, width) the camera and elevation maps are rendered at [px]; None: the
            policy's input size. ``exact.policy.eval.evaluate`` defaults it to the resolution of the recorded bags,
            so the policy sees images made the way its training images were (rendered, then area-resized).
        lidar_beams: (channels, azimuth samples) of the LiDAR, None: the sensors file (as ``exact generate``).
        jpeg_quality: JPEG quality the camera frames are encoded with before the policy sees them (the bags'
            encoding: 90); 0 feeds the raw rendering.
        max_steps: Step limit per episode; None: ``exact.sim.episode.MAX_STEPS`` of the task.
        still_s: The episode ends once the machine, after having moved, stood still this long [s].
        still_speed: Joint speed below which a joint counts as still [rad/s].
    """

    episodes: int = 50
    seed_base: int = 1_000_000
    plant: str = 'realistic'
    render_resolution: tuple[int, ...] | None = None
    lidar_beams: tuple[int, ...] | None = None
    jpeg_quality: int = 90
    max_steps: int | None = None
    still_s: float = 2.0
    still_speed: float = 0.005

    def __post_init__(self) -> None:
        if self.episodes < 0:
            raise ValueError(f'episodes: must be >= 0, got {self.episodes}')
        if self.seed_base < 0:
            raise ValueError(f'seed_base: must be >= 0, got {self.seed_base}')
        for name in ('render_resolution', 'lidar_beams'):
            value = getattr(self, name)
            if value is not None:
                value = tuple(int(v) for v in value)
                object.__setattr__(self, name, value)
                if len(value) != 2 or min(value) < 1:
                    raise ValueError(f'{name}: expected two positive integers, got {list(value)}')
        if not 0 <= self.jpeg_quality <= 100:
            raise ValueError(f'jpeg_quality: must be in 0 .. 100 (0 = raw), got {self.jpeg_quality}')
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f'max_steps: must be >= 1, got {self.max_steps}')
        if not self.still_s > 0 or not self.still_speed > 0:
            raise ValueError(f'still_s and still_speed: must be > 0, got {self.still_s}, {self.still_speed}')

    def seed(self, index: int) -> int:
        """Seed of episode ``index``."""
        return self.seed_base + int(index)


@dataclass
class ClosedLoopEpisode:
    """One closed-loop episode.

    Attributes:
        index, seed: Episode number and the seed of its start state.
        start_joints: (4,) true joints at the start [rad].
        success: The task's criterion (``exact.operators.criteria``).
        steps: Steps run.
        reason: 'still' (stood still ``still_s`` after moving) or 'step_limit'.
        tip_error: Final tip distance to the task's target [m] (NaN for dig_dump).
        dumped: Soil in the dump zone at the end [m^3].
        detail: The criterion's text.
        tips: (steps + 1, 3) true bucket-tip positions [m], the start included.
        valves: (steps, 4) valve commands applied [counts].
        actions: (steps, A) the policy's actions ([counts] or [rad]).
        step_s: (steps,) wall time of each policy step [s].
        margin: The criterion's relative slack at the end (``exact.operators.criteria.margin``; >= 0: success).
        done_step: Steps until the task was done: the first step from which the criterion held to the end (its
            settling time in steps; None when it does not hold at the end). An episode ends ``still_s`` after the
            machine stops, so ``steps`` also counts how long the policy went on moving after the task was done.
    """

    index: int
    seed: int
    start_joints: np.ndarray
    success: bool
    steps: int
    reason: str
    tip_error: float
    dumped: float
    detail: str
    tips: np.ndarray
    valves: np.ndarray
    actions: np.ndarray
    step_s: np.ndarray = field(repr=False)
    margin: float = math.nan
    done_step: int | None = None

    def summary(self) -> dict[str, Any]:
        """Plain-data record (for metrics JSON)."""
        return {'index': self.index, 'seed': self.seed, 'success': self.success, 'steps': self.steps,
                'reason': self.reason, 'tip_error_m': self.tip_error, 'dumped_m3': self.dumped,
                'margin': self.margin, 'done_step': self.done_step, 'detail': self.detail,
                'start_joints': self.start_joints.tolist()}


class ClosedLoop:
    """The virtual excavator, the task's operator (start states, valve map) and the episode loop.

    Args:
        task: 'reach', 'dig_dump' or 'dig_dump_return'.
        config: Closed-loop settings.
        streams: Image streams the policies take ('camera', 'dig', 'dump').
        action_mode: 'valve' or 'joint'.
        image_size: (height, width) of the policy's input, the render size when the config gives none [px].
    """

    def __init__(self, task: str, config: ClosedLoopConfig, streams: tuple[str, ...], action_mode: str,
                 image_size: tuple[int, int]) -> None:
        if task not in TASK_ACTION_MODE:
            raise ValueError(f'task: unknown task {task!r}; known: {list(TASK_ACTION_MODE)}')
        self.task = task
        self.config = config
        self.streams = tuple(streams)
        self.action_mode = action_mode
        self.resolution = tuple(config.render_resolution or image_size)
        self.max_steps = config.max_steps or MAX_STEPS[task]
        self.sim = VirtualExcavator(SimConfig(plant=config.plant, resolution=self.resolution,
                                              lidar_beams=config.lidar_beams))
        self.operator = ScriptedOperator(task, self.sim)
        self.tracker = JointTracker(self.operator.map, dt=self.sim.config.dt)
        self.needs_lidar = any(s in ('dig', 'dump') for s in self.streams)

    def start(self, index: int) -> np.random.Generator:
        """Reset the simulator to the start state of episode ``index``; returns the episode's generator."""
        rng = np.random.default_rng(self.config.seed(index))
        q0 = self.operator.start_pose(rng)
        self.sim.reset(q0, t0=0.0, seed=int(rng.integers(2**31)))
        return rng

    def start_joints(self, count: int | None = None) -> np.ndarray:
        """(n, 4) start joints of the first ``count`` (default: all) episodes [rad], without running them."""
        n = self.config.episodes if count is None else int(count)
        out = np.empty((n, N_JOINTS))
        for i in range(n):
            rng = np.random.default_rng(self.config.seed(i))
            out[i] = kinematics.clip_to_limits(self.sim.machine, self.operator.start_pose(rng))
        return out

    def observe(self) -> dict[str, np.ndarray]:
        """The policy's images of the current state, prepared as the bags store them."""
        obs = self.sim.observe(camera='camera' in self.streams, lidar=self.needs_lidar)
        images: dict[str, np.ndarray] = {}
        for name in self.streams:
            if name == 'camera':
                frame = obs.camera
                if self.config.jpeg_quality > 0:
                    frame = bagio.decode_image(bagio.make_compressed_image(0.0, frame,
                                                                           quality=self.config.jpeg_quality))
                images[name] = frame
            else:
                images[name] = obs.elevation[name]
        return images

    def run_episode(self, runner: Runner, index: int,
                    on_step: Callable[[int, Any, VirtualExcavator], None] | None = None) -> ClosedLoopEpisode:
        """Episode ``index`` driven by ``runner`` (reset here); see the module docstring for the rules.
        ``on_step(step, info, sim)``: called after every simulator step (1-based ``step``, the step's ``StepInfo``)
        to record what the episode does not keep (``tools/episode_trace.py``)."""
        self.start(index)
        sim, cfg = self.sim, self.config
        start_joints = sim.q.copy()
        start_tip = sim.tip()
        runner.reset()
        self.tracker.reset()
        dt = sim.config.dt
        still_needed = int(np.ceil(cfg.still_s / dt - 1e-9))
        tips, valves, actions, step_s = [start_tip], [], [], []
        moved, still, reason, done = False, 0, 'step_limit', None
        for step in range(1, self.max_steps + 1):
            q_meas = sim.measure_joints()
            images = self.observe()
            t0 = time.perf_counter()
            out = runner.step(q_meas, images)
            step_s.append(time.perf_counter() - t0)
            action = np.asarray(out[0], dtype=np.float64)
            if not np.all(np.isfinite(action)):
                raise FloatingPointError(f'closed loop, episode {index}: the policy returned {action.tolist()}')
            if self.action_mode == 'valve':
                valve = np.clip(action, VALVE_MIN, VALVE_MAX)
            else:
                valve = self.tracker.command(action, q_meas)
            info = sim.step(valve)
            actions.append(action)
            valves.append(info.valve)
            tips.append(sim.tip())
            if on_step is not None:
                on_step(step, info, sim)
            if criteria.evaluate(self.task, sim, start_tip, step).success:
                done = step if done is None else done
            else:
                done = None
            if float(np.max(np.abs(info.qdot))) >= cfg.still_speed:
                moved, still = True, 0
            else:
                still += 1
            if moved and still >= still_needed:
                reason = 'still'
                break
        steps = len(valves)
        outcome = criteria.evaluate(self.task, sim, start_tip, steps)
        return ClosedLoopEpisode(index=index, seed=cfg.seed(index), start_joints=start_joints,
                                 success=bool(outcome.success), steps=steps, reason=reason,
                                 tip_error=float(outcome.tip_error), dumped=float(outcome.dumped),
                                 detail=outcome.detail, tips=np.array(tips), valves=np.array(valves),
                                 actions=np.array(actions), step_s=np.array(step_s), margin=float(outcome.margin),
                                 done_step=done if outcome.success else None)

    def run(self, runner: Runner, progress: bool = False, desc: str = 'closed loop',
            on_episode: Callable[[ClosedLoopEpisode], None] | None = None) -> list[ClosedLoopEpisode]:
        """All ``config.episodes`` episodes with one runner."""
        out = []
        with tqdm(total=self.config.episodes, desc=desc, unit='episode', disable=not progress,
                  dynamic_ncols=True) as bar:
            for i in range(self.config.episodes):
                ep = self.run_episode(runner, i)
                out.append(ep)
                if on_episode is not None:
                    on_episode(ep)
                bar.update(1)
                bar.set_postfix(ok=f'{sum(e.success for e in out)}/{len(out)}')
        return out

    def operator_reference(self, index: int) -> dict[str, Any]:
        """The scripted operator from the start state of episode ``index`` (no rendering): its outcome."""
        log = run_episode(self.task, self.sim, self.operator, np.random.default_rng(self.config.seed(index)),
                          render=False)
        o = log.outcome
        return {'index': index, 'success': bool(o.success), 'steps': int(o.steps), 'detail': o.detail,
                'valves': log.valve}


__all__ = ['REASONS', 'ClosedLoop', 'ClosedLoopConfig', 'ClosedLoopEpisode', 'OfflineResult', 'Runner', 'integrate',
           'next_joints', 'offline_protocol']
