"""Training data of the ACT policy: schema bags -> (joints, images, action chunk) samples, cached in memory.

One bag is one episode (:mod:`exact.data.schema`); recordings of the simulator and of people driving the machine
over the remote control (the ``recorder`` node) look the same, so any directory of schema bags works. Sample t
of an episode is

    state          joints[t] (+ tip position)     (state_input_dim,)  normalised   [rad] ([m]) before normalisation
    images         every configured stream at t   (N, H, W, 3)  uint8, resized to the config's resolution
    actions        a[t .. t + K - 1]              (K, A)        normalised   [counts] or [rad] before
    action_is_pad  steps past the episode end     (K,)          bool, True = padded

Actions come from ``/excavator/valve_cmd`` [counts] (``action_mode`` 'valve': reach, dig_dump; a bag recorded
over the remote control whose ``/excavator/valve_cmd`` has no messages at all: the operator's ``/rc/valve_cmd``)
or from ``/excavator/joint_target`` [rad] ('joint': dig_dump_return). The choice is made from the messages read,
never from the counts of ``metadata.yaml`` (``choose_action_topic``), and each episode says which topic it used
(``EpisodeArrays.action_topic``; the trainer logs it and writes it to ``metrics.json``). Every topic goes through
bagio's timeline check (``exact.data.bagio.clean_timeline``, the same as the workbench's: stamps going backwards
are an error naming the bag and the topic, duplicated stamps are dropped and counted in
``EpisodeArrays.duplicates``) and is aligned to the joint-state timeline by ``exact.data.bagio.load_episode``
(nearest header stamp within ``tolerance``). Images are decoded
and resized ONCE at load and kept as uint8 (memory: steps x streams x H x W x 3 bytes, e.g. 12 episodes x 400
steps x 3 streams at 96x128 = 0.5 GiB); the trainer converts a batch to floats with
``exact.policy.normalize.images_to_tensor``.

Bad data is an error naming the bag and the topic, never dropped: a missing topic or stream, steps without an
action or frame within the tolerance (how many, and which), non-finite joints, too few steps.

Tasks: ``resolve_task_config`` sets the image streams (reach: camera; dig_dump, dig_dump_return: camera, dig,
dump) and the action mode (dig_dump_return: joint) of a config; ``split_episodes`` holds one episode out for
validation as in the paper.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset
from tqdm import tqdm

from exact.constants import TASK_ACTION_MODE, TASKS
from exact.data import bagio, schema
from exact.policy.config import PolicyConfig
from exact.policy.features import state_input
from exact.policy.normalize import Normalizer, prepare_image
from exact.policy.training.chunks import make_chunks

#: Image streams each task feeds the policy (the paper adds the elevation maps where the task digs and dumps).
TASK_STREAMS: dict[str, tuple[str, ...]] = {
    'reach': ('camera',),
    'dig_dump': ('camera', 'dig', 'dump'),
    'dig_dump_return': ('camera', 'dig', 'dump'),
}
#: Topic the actions of each action mode are read from.
ACTION_TOPICS: dict[str, str] = {'valve': schema.VALVE_CMD, 'joint': schema.JOINT_TARGET}
#: Topics the actions of each action mode may come from, in order of preference (``choose_action_topic``): the
#: first that has messages in the bag. A remote-control recording has the operator's commands on /rc/valve_cmd.
ACTION_TOPIC_CHOICES: dict[str, tuple[str, ...]] = {'valve': (schema.VALVE_CMD, schema.RC_VALVE_CMD),
                                                    'joint': (schema.JOINT_TARGET,)}
#: Default alignment tolerance between a joint state and the action / frame of the same step [s] (half a period).
DEFAULT_TOLERANCE_S: float = 0.05

_DEFAULTS = PolicyConfig()
#: A joint moving slower than this counts as still when looking for pauses [rad/s] (above the encoder noise).
PAUSE_STILL_SPEED: float = 0.05
#: Shortest run of unchanged actions that counts as a pause [steps].
PAUSE_MIN_STEPS: int = 3


class DatasetError(bagio.BagError):
    """A bag cannot be used as training data; the message names the bag and, where it applies, the topic."""


@dataclasses.dataclass
class EpisodeArrays:
    """One episode ready for training (data units, images resized).

    Attributes:
        path: The bag.
        joints: (T, state_dim) measured joint positions [rad].
        actions: (T, action_dim) actions [counts] (valve mode) or [rad] (joint mode).
        images: (T, N, H, W, 3) uint8 frames of the configured streams, in the config's order.
        streams: Stream names of ``images``' second axis.
        action_topic: The topic the actions were read from (``choose_action_topic``).
        duplicates: topic -> messages dropped for a duplicated header stamp (bagio's timeline check; only topics
            where any were).
        warnings: One line per such topic, naming the bag (for the training log).
    """

    path: Path
    joints: np.ndarray
    actions: np.ndarray
    images: np.ndarray
    streams: tuple[str, ...]
    action_topic: str = ''
    duplicates: dict[str, int] = dataclasses.field(default_factory=dict)
    warnings: list[str] = dataclasses.field(default_factory=list)

    @property
    def name(self) -> str:
        """Bag directory name (what ``--val-episode`` refers to)."""
        return self.path.name

    def __len__(self) -> int:
        return int(self.joints.shape[0])


# ----------------------------------------------------------------------------------------------------------
# task -> configuration


def check_task(task: str) -> str:
    """Return ``task`` if it is one of ``TASKS``, else raise ``ValueError`` listing them."""
    if task not in TASKS:
        raise ValueError(f'task: unknown task {task!r}; known: {list(TASKS)}')
    return task


def resolve_task_config(config: PolicyConfig, task: str, streams: Sequence[str] | None = None,
                        action_mode: str | None = None) -> tuple[PolicyConfig, list[str]]:
    """Apply the task's image streams and action mode to ``config``; returns the config and what was decided.

    Precedence per field: an explicit argument (``streams``, ``action_mode``: the CLI's ``--streams`` and
    ``--action-mode``) > a config value that differs from ``PolicyConfig``'s default (the file deliberately
    says otherwise) > the task's value. The shipped ``params/policy/*.yaml`` spell out the defaults
    (``[camera]``, ``valve``), so with them the task decides; to train a dig task on the camera alone, pass
    ``streams=['camera']``. Applying it twice gives the same config. ``valve_dead_zone`` only applies to valve
    actions: a joint-target task drops it (and says so).
    """
    check_task(task)
    notes = []
    changes: dict[str, Any] = {}
    for name, given, task_value in (('image_streams', tuple(streams) if streams else None, TASK_STREAMS[task]),
                                    ('action_mode', action_mode, TASK_ACTION_MODE[task])):
        have = getattr(config, name)
        if given is not None:
            value, why = given, 'given explicitly'
        elif have != getattr(_DEFAULTS, name):
            value, why = have, 'from the config'
        else:
            value, why = task_value, f'from task {task}'
        if value != task_value:
            why += f' (task {task} would use {_show(task_value)})'
        notes.append(f'{name} {_show(value)}: {why}')
        changes[name] = value
    if changes['action_mode'] != 'valve' and config.valve_dead_zone is not None:
        changes['valve_dead_zone'] = None
        notes.append(f'valve_dead_zone: dropped (action_mode {changes["action_mode"]!r} learns joint targets)')
    return config.replace(**changes), notes


# ----------------------------------------------------------------------------------------------------------
# splitting


def split_episodes(paths: str | Path | Iterable[str | Path], val_episode: str | None = None) -> tuple[list[Path], Path]:
    """Hold one episode out for validation (the paper keeps one per task for testing).

    Args:
        paths: Bags and directories of bags.
        val_episode: Name (bag directory name) or path of the held-out bag; None takes the last bag in sorted
            order of names (deterministic).

    Returns:
        (training bags sorted by name, held-out bag).
    """
    bags = sorted(bagio.bag_paths(paths), key=lambda p: (p.name, str(p)))
    names = [p.name for p in bags]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f'episodes: several bags share the name(s) {dup}; names must identify episodes')
    if len(bags) < 2:
        raise ValueError(f'episodes: need at least 2 bags (training + one held out), found {len(bags)} in '
                         f'{[str(p) for p in bags] or paths}')
    if val_episode is None:
        held = bags[-1]
    else:
        wanted = Path(val_episode)
        matches = [p for p in bags if p.name == wanted.name and (len(wanted.parts) == 1 or
                                                                  p.resolve() == wanted.resolve())]
        if not matches:
            raise ValueError(f'val_episode: no bag named {val_episode!r}; episodes: {names}')
        held = matches[0]
    return [p for p in bags if p != held], held


# ----------------------------------------------------------------------------------------------------------
# loading


def required_topics(config: PolicyConfig) -> dict[str, str]:
    """Topic -> what it is needed for, for ``config``'s action mode and image streams.

    The action topic given is the preferred one; ``choose_action_topic`` decides per bag (valve mode: a bag
    without /excavator/valve_cmd messages uses /rc/valve_cmd).
    """
    needed = {schema.JOINT_STATES: 'the joint-state observation',
              ACTION_TOPICS[config.action_mode]: f'the actions (action_mode {config.action_mode})'}
    for stream in config.image_streams:
        needed[schema.IMAGE_TOPICS[stream]] = f'image stream {stream!r}'
    return needed


def choose_action_topic(action_mode: str, messages: dict[str, int]) -> str | None:
    """The topic the actions come from, decided from the messages actually read (never from metadata counts).

    Args:
        action_mode: 'valve' or 'joint'.
        messages: topic -> number of messages read from the bag (e.g. ``bagio.Episode.messages``).

    Returns:
        The first of ``ACTION_TOPIC_CHOICES[action_mode]`` with at least one message: valve mode takes
        /excavator/valve_cmd whenever it has messages and the remote control's /rc/valve_cmd only when the bag
        has no /excavator/valve_cmd messages at all; joint mode takes /excavator/joint_target. None: none has any.
    """
    for topic in ACTION_TOPIC_CHOICES[action_mode]:
        if messages.get(topic, 0) > 0:
            return topic
    return None


def load_episode_arrays(path: str | Path, config: PolicyConfig, tolerance: float = DEFAULT_TOLERANCE_S,
                        min_steps: int | None = None, task: str | None = None,
                        on_frame: Callable[[], None] | None = None) -> EpisodeArrays:
    """Read one bag into ``EpisodeArrays`` for ``config`` (streams, resolution, action mode).

    Args:
        path: The bag.
        config: Policy configuration (use ``resolve_task_config`` first for a task).
        tolerance: Alignment tolerance of actions and frames to the joint states [s].
        min_steps: Fewest steps an episode may have; default ``config.chunk_size`` (a shorter episode has no
            unpadded chunk at all).
        task: Only named in error messages.
        on_frame: Called once per step after its frames are decoded (progress bars).

    Raises:
        DatasetError: naming the bag and topic, for every problem listed in the module docstring.
    """
    path = Path(path)
    min_steps = config.chunk_size if min_steps is None else int(min_steps)
    for_what = f' (task {task})' if task else ''
    needed = required_topics(config)
    preferred = ACTION_TOPICS[config.action_mode]
    choices = ACTION_TOPIC_CHOICES[config.action_mode]
    try:
        present = bagio.bag_topics(path)  # the topics the storage files hold (whether any messages: read below)
    except bagio.BagError as exc:
        raise DatasetError(path, exc.reason, exc.topic) from exc
    for topic, what in needed.items():
        if topic not in present and not (topic == preferred and any(c in present for c in choices)):
            raise DatasetError(path, f'topic missing: needed for {what}{for_what}; the bag has '
                                     f'{sorted(present)}', topic)
    others = [t for t in needed if t != preferred]
    try:
        ep = bagio.load_episode(path, topics=others + list(choices), tolerance=tolerance, require=others)
    except bagio.BagError as exc:
        reason = exc.reason
        if exc.topic in needed and reason == 'topic has no messages':
            reason += f': needed for {needed[exc.topic]}{for_what}'
        raise DatasetError(path, reason, exc.topic) from exc
    action_topic = choose_action_topic(config.action_mode, ep.messages)
    if action_topic is None:
        alt = f' (nor has {", ".join(choices[1:])})' if len(choices) > 1 else ''
        raise DatasetError(path, f'topic has no messages{alt}: needed for {needed[preferred]}{for_what}', preferred)
    steps = len(ep)
    if steps < min_steps:
        raise DatasetError(path, f'episode has {steps} steps, fewer than the {min_steps} needed (chunk_size '
                                 f'{config.chunk_size}; lower min_steps to accept it)', schema.JOINT_STATES)
    joints = np.asarray(ep.joints, dtype=np.float64)
    if joints.shape[1] != config.state_dim:
        raise DatasetError(path, f'joint states have {joints.shape[1]} values, the policy expects state_dim '
                                 f'{config.state_dim}', schema.JOINT_STATES)
    _check_finite(path, schema.JOINT_STATES, joints, 'steps have non-finite joint positions', tolerance=None)
    actions = {schema.VALVE_CMD: ep.valve, schema.RC_VALVE_CMD: ep.rc_valve,
               schema.JOINT_TARGET: ep.joint_target}[action_topic]
    actions = np.asarray(actions, dtype=np.float64)
    if actions.shape[1] != config.action_dim:
        raise DatasetError(path, f'actions have {actions.shape[1]} values, the policy expects action_dim '
                                 f'{config.action_dim}', action_topic)
    _check_finite(path, action_topic, actions, 'steps have no action', tolerance)
    images = np.empty((steps, config.num_streams, config.image_height, config.image_width, 3), dtype=np.uint8)
    frames = [ep.images[stream] for stream in config.image_streams]
    no_frame: dict[str, list[int]] = {stream: [] for stream in config.image_streams}
    for t in range(steps):
        for n, (stream, seq) in enumerate(zip(config.image_streams, frames)):
            try:
                images[t, n] = prepare_image(seq[t], config.image_height, config.image_width, f'{stream} frame {t}')
            except IndexError:  # no frame within the tolerance of this step
                no_frame[stream].append(t)
            except ValueError as exc:
                raise DatasetError(path, str(exc), schema.IMAGE_TOPICS[stream]) from exc
        if on_frame is not None:
            on_frame()
    for stream, missing in no_frame.items():
        if missing:
            raise DatasetError(path, _missing_message(len(missing), steps, np.array(missing),
                                                      f'steps have no {stream!r} frame', tolerance),
                               schema.IMAGE_TOPICS[stream])
    return EpisodeArrays(path=path, joints=joints, actions=actions, images=images, streams=config.image_streams,
                         action_topic=action_topic, duplicates=ep.duplicates, warnings=ep.warnings)


def load_all(paths: str | Path | Iterable[str | Path], config: PolicyConfig, tolerance: float = DEFAULT_TOLERANCE_S,
             min_steps: int | None = None, task: str | None = None, progress: bool = True) -> list[EpisodeArrays]:
    """``load_episode_arrays`` for every bag, with one tqdm bar over all steps (``progress``)."""
    bags = bagio.bag_paths(paths)
    counted = []  # joint-state messages the files hold (the timeline check may drop duplicates among them)
    for p in bags:
        try:
            counted.append(bagio.bag_topics(p).get(schema.JOINT_STATES, ('', 0))[1])
        except bagio.BagError as exc:
            raise DatasetError(p, exc.reason, exc.topic) from exc
    out = []
    with tqdm(total=sum(counted), unit='step', desc='loading episodes', disable=not progress,
              dynamic_ncols=True) as bar:
        for p, n in zip(bags, counted):
            bar.set_postfix_str(p.name)
            start = bar.n
            out.append(load_episode_arrays(p, config, tolerance, min_steps, task, on_frame=lambda: bar.update(1)))
            if n > bar.n - start:  # duplicates were dropped: the bar still ends at its total
                bar.update(n - (bar.n - start))
    return out


def data_summary(episodes: Sequence[EpisodeArrays]) -> dict[str, Any]:
    """What the episodes' actions came from and what the timeline check dropped, for logs and metrics.

    Returns:
        ``action_topics`` (topic -> number of episodes), ``episode_action_topics`` (episode -> topic) and
        ``duplicates_dropped`` (episode -> topic -> messages dropped; only episodes where any were).
    """
    topics: dict[str, int] = {}
    for e in episodes:
        topics[e.action_topic] = topics.get(e.action_topic, 0) + 1
    return {'action_topics': topics, 'episode_action_topics': {e.name: e.action_topic for e in episodes},
            'duplicates_dropped': {e.name: dict(e.duplicates) for e in episodes if e.duplicates}}


def data_log_lines(episodes: Sequence[EpisodeArrays]) -> list[str]:
    """Log lines: which topic the actions of which episodes came from; every bag that had duplicates dropped."""
    by_topic: dict[str, list[str]] = {}
    for e in episodes:
        by_topic.setdefault(e.action_topic, []).append(e.name)
    lines = [f'actions of {len(names)} episode{"s" if len(names) != 1 else ""} from {topic}: {", ".join(names)}'
             for topic, names in by_topic.items()]
    for e in episodes:
        lines += [f'warning: {w}' for w in e.warnings]
    return lines


# ----------------------------------------------------------------------------------------------------------
# the dataset


class EpisodeDataset(Dataset):
    """All samples of some episodes, in memory; ``dataset[i]`` is a dict of tensors (see the module docstring).

    Args:
        source: Bags / directories of bags, or already loaded ``EpisodeArrays``.
        config: Policy configuration; with ``task`` it is first passed through ``resolve_task_config``.
        task: Task name (sets streams and action mode; named in errors), or None to use ``config`` as it is.
        normalizer: Statistics to normalise with (a validation set passes the training set's); None fits them on
            these episodes.
        tolerance: Alignment tolerance [s] (when loading bags).
        min_steps: Fewest steps per episode (default ``chunk_size``).
        progress: Show a tqdm bar while loading bags.

    Attributes:
        config: The (resolved) configuration.
        episodes: The ``EpisodeArrays``, in order.
        normalizer: The statistics in use.
        episode_index, step_index: (n,) episode and step of every sample.
    """

    def __init__(self, source: str | Path | Sequence[str | Path] | Sequence[EpisodeArrays], config: PolicyConfig,
                 task: str | None = None, normalizer: Normalizer | None = None,
                 tolerance: float = DEFAULT_TOLERANCE_S, min_steps: int | None = None, progress: bool = True) -> None:
        if task is not None:
            config, _ = resolve_task_config(config, task)
        self.config = config
        self.task = task
        if isinstance(source, (str, Path)):
            source = [source]
        source = list(source)
        if not source:
            raise ValueError('EpisodeDataset: no episodes given')
        if all(isinstance(s, EpisodeArrays) for s in source):
            episodes = source
        elif any(isinstance(s, EpisodeArrays) for s in source):
            raise TypeError('EpisodeDataset: give either bag paths or EpisodeArrays, not a mix')
        else:
            episodes = load_all(bagio.bag_paths(source), config, tolerance, min_steps, task, progress)
        for ep in episodes:
            want = (config.num_streams, config.image_height, config.image_width, 3)
            if ep.streams != config.image_streams or ep.images.shape[1:] != want:
                raise ValueError(f'{ep.path}: episode was loaded for streams {list(ep.streams)} at '
                                 f'{ep.images.shape[2:4]}, the config wants {list(config.image_streams)} at '
                                 f'{want[1:3]}')
        self.dropped_pause_steps = 0
        if config.drop_pauses:
            kept = []
            for ep in episodes:
                keep = ~pause_steps(ep.joints, ep.actions)
                self.dropped_pause_steps += int((~keep).sum())
                kept.append(_steps(ep, keep))
            episodes = kept
        self.trimmed_hold_steps = 0
        if config.final_hold_keep is not None:
            kept = []
            for ep in episodes:
                end = min(len(ep), final_hold_start(ep.joints, ep.actions) + config.final_hold_keep)
                self.trimmed_hold_steps += len(ep) - end
                kept.append(_steps(ep, slice(0, end)))
            episodes = kept
        inputs = [state_input(e.joints, config) for e in episodes]  # joints (+ tip): exact.policy.features
        self.normalizer = normalizer or Normalizer.fit(inputs, [e.actions for e in episodes], config.valve_dead_zone)
        if self.normalizer.state_dim != config.state_input_dim or self.normalizer.action_dim != config.action_dim:
            raise ValueError(f'EpisodeDataset: normalizer dims ({self.normalizer.state_dim}, '
                             f'{self.normalizer.action_dim}) do not match the config ({config.state_input_dim}, '
                             f'{config.action_dim})')
        states, chunks, pads = [], [], []
        for ep, x in zip(episodes, inputs):
            states.append(self.normalizer.normalize_state(x).astype(np.float32))  # (T, S)
            chunk, pad = make_chunks(self.normalizer.normalize_action(ep.actions), config.chunk_size)  # (T, K, A)
            chunks.append(chunk.astype(np.float32))
            pads.append(pad)
        lengths = [len(e) for e in episodes]
        self.episode_index = np.repeat(np.arange(len(episodes)), lengths)  # (n,)
        self.step_index = np.concatenate([np.arange(n) for n in lengths])  # (n,)
        # one contiguous array per field: a batch is one fancy index, no per-sample collation
        self._state = torch.from_numpy(np.concatenate(states))  # (n, S) float32
        self._actions = torch.from_numpy(np.concatenate(chunks))  # (n, K, A) float32
        self._pad = torch.from_numpy(np.concatenate(pads))  # (n, K) bool
        self._images = torch.from_numpy(np.concatenate([e.images for e in episodes]))  # (n, N, H, W, 3) uint8
        # keep the episodes as views into the one concatenated copy (the caller's arrays can then be freed)
        starts = np.concatenate([[0], np.cumsum(lengths)])
        self.episodes: list[EpisodeArrays] = [dataclasses.replace(e, images=self._images[a:b].numpy())
                         for e, a, b in zip(episodes, starts[:-1], starts[1:])]

    def __len__(self) -> int:
        return int(self._state.shape[0])

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        if not -len(self) <= index < len(self):
            raise IndexError(f'sample {index} out of range for {len(self)} samples')
        return {'state': self._state[index], 'images': self._images[index], 'actions': self._actions[index],
                'action_is_pad': self._pad[index]}

    def batch(self, indices: Sequence[int] | np.ndarray | torch.Tensor) -> dict[str, torch.Tensor]:
        """Samples ``indices`` stacked: state (B, S), images (B, N, H, W, 3) uint8, actions (B, K, A), pad (B, K)."""
        idx = torch.as_tensor(np.asarray(indices, dtype=np.int64))
        return {'state': self._state[idx], 'images': self._images[idx], 'actions': self._actions[idx],
                'action_is_pad': self._pad[idx]}

    @property
    def names(self) -> list[str]:
        """Episode (bag) names."""
        return [e.name for e in self.episodes]

    @property
    def image_bytes(self) -> int:
        """Memory held by the cached frames [bytes]."""
        return int(self._images.numel())


def pause_steps(joints: np.ndarray, actions: np.ndarray, dt: float = 0.1, still_speed: float = PAUSE_STILL_SPEED,
                min_steps: int = PAUSE_MIN_STEPS) -> np.ndarray:
    """(T,) bool: the steps of the operator's pauses (see ``PolicyConfig.drop_pauses``).

    A pause is a run of at least ``min_steps`` steps whose action equals the step before's (valve: levers
    released, no tremor; joint: target held) while every joint moves slower than ``still_speed`` (central
    difference of the joint positions), and which does not reach the last step (standing still at the end is
    the task's outcome, and is kept).
    """
    idle = _idle_steps(joints, actions, dt, still_speed)
    n = len(idle)
    if n < 3:
        return np.zeros(n, dtype=bool)
    out = np.zeros(n, dtype=bool)
    start = None
    for t in range(n + 1):
        if t < n and idle[t]:
            start = t if start is None else start
            continue
        if start is not None and t < n and t - start >= min_steps:
            out[start:t] = True
        start = None
    return out


def final_hold_start(joints: np.ndarray, actions: np.ndarray, dt: float = 0.1,
                     still_speed: float = PAUSE_STILL_SPEED) -> int:
    """First step of the episode's final hold: the trailing run of steps in which every joint moves slower than
    ``still_speed``; ``len(actions)`` when the episode ends moving. Unlike ``pause_steps`` the action may change:
    an operator's hand trembles on a released lever inside the valves' dead zone, which moves nothing."""
    still = _idle_steps(joints, actions, dt, still_speed, same_action=False)
    start = len(still)
    while start > 0 and still[start - 1]:
        start -= 1
    return start


# ----------------------------------------------------------------------------------------------------------
# helpers


def _steps(ep: EpisodeArrays, index: np.ndarray | slice) -> EpisodeArrays:
    """The episode restricted to the steps ``index`` selects (joints, actions and frames alike)."""
    return dataclasses.replace(ep, joints=ep.joints[index], actions=ep.actions[index], images=ep.images[index])


def _idle_steps(joints: np.ndarray, actions: np.ndarray, dt: float, still_speed: float,
                same_action: bool = True) -> np.ndarray:
    """(T,) bool: every joint is slower than ``still_speed`` and (``same_action``) the action equals the step
    before's."""
    joints = np.asarray(joints, dtype=np.float64)
    actions = np.asarray(actions, dtype=np.float64)
    n = len(actions)
    if n < 3:
        return np.zeros(n, dtype=bool)
    same = np.ones(n, dtype=bool)
    same[1:] = np.all(actions[1:] == actions[:-1], axis=1)
    speed = np.zeros_like(joints)
    speed[1:-1] = (joints[2:] - joints[:-2]) / (2 * dt)
    speed[0], speed[-1] = (joints[1] - joints[0]) / dt, (joints[-1] - joints[-2]) / dt
    still = np.all(np.abs(speed) < still_speed, axis=1)
    return same & still if same_action else still


def _check_finite(path: Path, topic: str, values: np.ndarray, what: str, tolerance: float | None) -> None:
    bad = np.flatnonzero(~np.all(np.isfinite(values), axis=1))
    if bad.size:
        raise DatasetError(path, _missing_message(bad.size, len(values), bad, what, tolerance), topic)


def _missing_message(count: int, steps: int, which: np.ndarray, what: str, tolerance: float | None) -> str:
    shown = ', '.join(str(int(i)) for i in which[:10]) + (', ...' if len(which) > 10 else '')
    within = f' within {tolerance:g} s of the joint state' if tolerance is not None else ''
    return (f'{count} of {steps} {what}{within} (steps {shown}); the episode is not used silently with gaps: '
            f're-record it, repair the bag, or leave it out')


def _show(value: Any) -> str:
    return repr(list(value)) if isinstance(value, tuple) else repr(value)


__all__ = ['ACTION_TOPICS', 'ACTION_TOPIC_CHOICES', 'DEFAULT_TOLERANCE_S', 'TASKS', 'TASK_ACTION_MODE',
           'TASK_STREAMS', 'DatasetError', 'EpisodeArrays', 'EpisodeDataset', 'check_task', 'choose_action_topic',
           'data_log_lines', 'data_summary', 'load_all', 'load_episode_arrays', 'required_topics',
           'resolve_task_config', 'split_episodes']
