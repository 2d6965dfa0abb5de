"""Evaluate a trained policy: the rows of a comparison by both protocols, the metrics file and the report.

``evaluate`` runs the stages of an evaluation, each a function of its own: the checkpoints (``load_policy``), the
rows (``build_rows``), the held-out data (``load_held_out``), the offline protocol (``run_offline``), the closed
loop (``run_closed_loop``) and the metrics (``assemble_metrics``, ``write_outputs``). The command line is
``exact.policy.eval.cli`` (``exact eval --checkpoint RUN --data DIR [--baselines] [--json]``):

    exact eval --checkpoint runs/reach --data bags/reach                       # offline + 50 closed-loop episodes
    exact eval --checkpoint runs/dig_dump --data bags/dig_dump --baselines --baseline-chunk1 runs/dd_c1/checkpoint.pt
    exact eval --checkpoint runs/reach/best.pt --data bags/reach --episodes 0 --json   # offline protocol only
    exact eval --checkpoint runs/reach_a runs/reach_b runs/reach_c --data bags/reach   # three trainings averaged

Two protocols (``exact.policy.eval.protocols``), every row of the comparison on the same data and start states:

- offline, the paper's pretest on the held-out bag (the trainer's split: the checkpoint's recorded
  ``val_episode``, else the last bag by name; ``--episode`` overrides): joints integrated from the policy's
  actions by a valve model (Eq. 1 by default, ``--valve-model`` for a fitted one), images replayed. Metrics:
  action L1 / RMSE per joint against the demonstration, joint-position RMSE of the integrated trajectory, bucket
  tip error, and the error above 1 Hz (``exact.policy.eval.metrics``).
- closed loop in the virtual excavator (realistic plant, rendered sensors) from ``--episodes`` (50) start states
  no training episode started from (seeds 1_000_000 + i): success rate by the scripted operators' criteria, and
  the spectrum of the valve commands against the demonstrations'.

Rows: ``act`` (the checkpoint as configured); with ``--baselines`` ``act`` is ACT with its own temporal
ensembling (m = 0.01; ``act_config`` adds the checkpoint's execution when that differs), with ensembling off
(``act_no_ensembling``), the chunk-1 behaviour-cloning checkpoint
(``--baseline-chunk1``, trained with ``params/policy/cpu_chunk1.yaml``) and the proposed change against ACT's
smoothing of fast valve commands, an execution horizon of a third of the chunk (``default_change``,
``exact.policy.execution``);
``--execution SPEC`` adds rows for further executions of the same checkpoint. Several ``--checkpoint`` runs are
averaged into one policy (``exact.policy.inference.PolicyAverage``) in every ACT row.

Outputs in ``--out`` (default ``RUN/eval``): ``eval_metrics.json``, ``report.html`` (self-contained) and the
PNGs it shows (``actions_offline.png``, ``joints_offline.png``, ``trajectory_offline.png``,
``trajectory_closed_loop.png``, ``spectra.png``, ``baselines.png``). ``--json`` prints the metrics to stdout.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from exact.config import ConfigError
from exact.constants import CONTROL_PERIOD_S, JOINT_NAMES, N_JOINTS, TASK_ACTION_MODE, TASKS
from exact.data import bagio, schema
from exact.hydraulics import load_model, plant_path
from exact.jsonutil import json_safe
from exact.machine import kinematics
from exact.machine.params import load_excavator
from exact.policy.checkpoint import Checkpoint, CheckpointError, load_checkpoint, run_checkpoints
from exact.policy.config import INPUT_FIELDS
from exact.policy.decoding import MachineDecoding, adapt_runner, machine_decoding
from exact.policy.eval import report as report_module
from exact.policy.eval.metrics import (
    HF_CUTOFF_HZ,
    WELCH_SEGMENT,
    mean_psd,
    nanmean,
    normalized_l1,
    percentiles_ms,
    psd,
    psd_metrics,
    signal_metrics,
    wilson_interval,
)
from exact.policy.eval.protocols import ClosedLoop, ClosedLoopConfig, ClosedLoopEpisode, OfflineResult, offline_protocol
from exact.policy.execution import Execution, parse_execution
from exact.policy.inference import AVERAGE_SHARED, PolicyAverage, PolicyRunner
from exact.policy.training.dataset import DatasetError, EpisodeArrays, load_episode_arrays, split_episodes

FORMAT = 'exact-eval-1'
#: The change evaluated against plain ACT with ``--baselines``: an execution horizon of this fraction of the chunk
#: (chunk 30: query every 10 steps = 1 s and ensemble the 3 overlapping chunks; ``exact.policy.execution``).
DEFAULT_CHANGE_FRACTION = 1 / 3
#: ACT's temporal-ensembling decay (Zhao et al. 2023): the 'act' row of ``--baselines`` is executed with it.
ACT_M = 0.01
#: Valve model of the offline protocol unless ``valve_model`` is given: the paper's Eq. 1.
DEFAULT_VALVE_MODEL = 'paper_linear'
METRICS_FILE = 'eval_metrics.json'


class EvalError(ValueError):
    """The checkpoint, the data or the options do not fit together; the message names the file."""


@dataclass
class Row:
    """One line of the comparison: a checkpoint executed one way.

    Attributes:
        name: Key in the metrics ('act', 'act_no_ensembling', 'bc_chunk1', 'act_horizon_h10', ...).
        label: Human-readable name.
        checkpoint: The loaded checkpoint (the first member of an average).
        execution: How its chunks are executed.
        members: Further checkpoints averaged with ``checkpoint`` (``exact.policy.inference.PolicyAverage``).
        runtime: Engine options of its runners (``PolicyRunner``'s ``backend``, ``threads``, ``autocast``).
    """

    name: str
    label: str
    checkpoint: Checkpoint
    execution: Execution
    members: tuple[Checkpoint, ...] = ()
    runtime: dict[str, Any] = dataclasses.field(default_factory=dict)
    decoding: MachineDecoding | None = None  # valve commands decoded for another machine (exact.policy.decoding)

    def runner(self, device: str | None = None) -> PolicyRunner:
        """A fresh ``PolicyRunner`` for this row (resizing images of another size, as the dataset does); a
        ``PolicyAverage`` of all members when the row has several."""
        cfg = self.checkpoint.config
        ensembler = self.execution.build(cfg.chunk_size, cfg.temporal_ensemble_m, cfg.temporal_ensemble_mode)
        if self.members:
            runners = [PolicyRunner(c.model, c.normalizer, device=device, resize=True, **self.runtime)
                       for c in (self.checkpoint, *self.members)]
            return adapt_runner(PolicyAverage(runners, ensembler=ensembler), self.decoding)
        return adapt_runner(PolicyRunner(self.checkpoint.model, self.checkpoint.normalizer, ensembler=ensembler,
                                         device=device, resize=True, **self.runtime), self.decoding)

    def describe(self) -> str:
        cfg = self.checkpoint.config
        return self.execution.describe(cfg.chunk_size, cfg.temporal_ensemble_m, cfg.temporal_ensemble_mode)


@dataclass
class Policy:
    """The checkpoints stage: the policy evaluated (``load_policy``)."""

    source: Path  # the first checkpoint (run directory or file) given
    path: Path  # the first checkpoint file
    checkpoint: Checkpoint
    task: str
    members: tuple[Checkpoint, ...] = ()  # further checkpoints averaged with it

    @property
    def paths(self) -> list[str]:
        return [str(self.path), *(str(m.path) for m in self.members)]


@dataclass
class HeldOut:
    """The data stage: the offline episode and what the protocols need with it (``load_held_out``)."""

    bags: list[Path]
    episode: Path
    train_bags: list[Path]
    seen: bool  # the episode was a training episode of the checkpoint (or a member)
    arrays: EpisodeArrays
    action_mode: str  # of the policy: what ``arrays.actions`` hold
    light: bagio.Episode  # joints, valve commands and the first stream, as recorded
    machine: Any
    valve_model: Any  # None for joint actions
    valve_model_name: str | None
    dt: float
    recorded_size: tuple[int, int]

    @property
    def first_images(self) -> dict[str, np.ndarray]:
        return {name: self.arrays.images[0, n] for n, name in enumerate(self.arrays.streams)}

    @property
    def demo_valves(self) -> list[np.ndarray]:
        valve = self.light.valve
        return [valve[np.all(np.isfinite(valve), axis=1)]] if valve is not None else []


@dataclass
class ClosedLoopResult:
    """The closed-loop stage: the episodes of every row and what the metrics say of them (``run_closed_loop``)."""

    episodes: dict[str, list[ClosedLoopEpisode]]
    info: dict[str, Any]  # config, start states, operator reference, 'rows': the metrics of every row
    demo_valves: list[np.ndarray]  # the demonstrations' valve commands the spectra are compared with
    operator_valves: list[np.ndarray] | None = None


# ----------------------------------------------------------------------------------------------------------
# the evaluation


def evaluate(checkpoint: str | Path | Sequence[str | Path], data: str | Path | Sequence[str | Path], *,
             out_dir: str | Path | None = None,
             task: str | None = None, episode: str | None = None, valve_model: str | Path | None = None,
             episodes: int = 50, seed_base: int = 1_000_000, baselines: bool = False,
             baseline_chunk1: str | Path | None = None, executions: Sequence[str] = (), plant: str = 'realistic',
             render_resolution: tuple[int, int] | None = None, lidar_beams: tuple[int, int] | None = None,
             jpeg_quality: int = 90, max_steps: int | None = None, still_s: float = 2.0,
             operator_reference: bool = True, device: str = 'cpu', threads: int | None = None,
             backend: str = 'torch', autocast: str | None = None, input_size: tuple[int, int] | None = None,
             machine_model: str | Path | None = None, act_execution: str | None = None, report: bool = True,
             progress: bool = False, hold_drift: bool = True) -> dict[str, Any]:
    """Evaluate a checkpoint on its data by both protocols; write the metrics JSON, figures and report.

    Args:
        checkpoint: Run directory (``checkpoint.pt`` in it) or checkpoint file; a list of several: every row of
            ACT runs them as one ``PolicyAverage`` (the first gives the held-out episode, the output directory
            and the normalisation of the offline metrics; all must be of the same task and fit together).
        data: Bags / directories of bags the policy was trained on (with the held-out episode).
        out_dir: Output directory (default: ``eval`` in the (first) run directory, or next to the checkpoint file).
        task: Task; default the checkpoint's (``extra['task']``, written by the trainer); must agree with it.
        episode: Bag (name) for the offline protocol; default the held-out one.
        valve_model: Valve-model YAML (or plant name) of the offline integration; default Eq. 1.
        episodes: Closed-loop episodes per row (0: none).
        seed_base: Seed of closed-loop episode i is ``seed_base + i``.
        baselines: Add 'act_no_ensembling', ``default_change`` and (with ``baseline_chunk1``) 'bc_chunk1' rows.
        baseline_chunk1: Chunk-1 checkpoint trained on the same data (its inputs must match).
        executions: Extra execution specs of the checkpoint (``exact.policy.execution``), one row each.
        plant, render_resolution, lidar_beams, jpeg_quality, max_steps, still_s: Closed-loop settings
            (``ClosedLoopConfig``); render_resolution None: the recorded bags' image size.
        operator_reference: Also run the scripted operator from the same start states (no rendering).
        device: Torch device of the policies.
        threads: torch CPU threads (None: leave torch's setting); onnxruntime's intra-op threads.
        backend: Inference runtime of every row ('torch', the reference, or 'onnxruntime': each row's models are
            exported in memory first); ``autocast``: the torch numeric mode (default: each checkpoint's);
            ``input_size``: (H, W) of the frames the engine takes, area-resized to the model's size inside the
            graph (``exact.policy.runtime.PolicyGraph``; frames of other sizes are resized to it first).
        machine_model: Fitted valve model (YAML) of the machine: every valve row decodes its commands for it
            (``exact.policy.decoding``; offline and closed loop); None: the training plant's decoding.
        hold_drift: With ``machine_model``: hold the model's drift at neutral with the valve (False: leave it).
        act_execution: Execution spec of the 'act' row (as ``act_policy -p execution:=SPEC``, e.g.
            'ensemble:m=0.01'); None: the checkpoint's own (``temporal_ensemble_m`` and ``_mode``).
        report: Write the figures and ``report.html``.
        progress: tqdm bars on stderr.

    Returns:
        The metrics (also written to ``eval_metrics.json``); see the report for what each means.

    Raises:
        EvalError: a checkpoint that does not fit the data (streams missing in the bag, other task ...).
        CheckpointError, BagError: unreadable files.
    """
    wall = time.perf_counter()
    if threads:
        torch.set_num_threads(int(threads))
    policy = load_policy(checkpoint, task, device)
    first = policy.source
    out = Path(out_dir) if out_dir is not None else (first if first.is_dir() else policy.path.parent) / 'eval'
    closed_cfg = ClosedLoopConfig(episodes=episodes, seed_base=seed_base, plant=plant,
                                  render_resolution=render_resolution, lidar_beams=lidar_beams,
                                  jpeg_quality=jpeg_quality, max_steps=max_steps, still_s=still_s)
    rows = build_rows(policy, baselines=baselines, baseline_chunk1=baseline_chunk1, executions=executions,
                      act_execution=act_execution, device=device)
    decoding = None
    if machine_model and policy.checkpoint.config.action_mode == 'valve':
        decoding = machine_decoding(machine_model, dead_zone=policy.checkpoint.config.valve_dead_zone,
                                    hold_drift=hold_drift)
    for row in rows:
        row.runtime = {'backend': backend, 'threads': threads, 'autocast': autocast, 'input_size': input_size}
        row.decoding = decoding if row.checkpoint.config.action_mode == 'valve' else None
    held = load_held_out(data, policy, episode, valve_model)
    if closed_cfg.render_resolution is None:
        closed_cfg = dataclasses.replace(closed_cfg, render_resolution=held.recorded_size)
    offline, offline_rows = run_offline(rows, held, device, progress)
    closed = run_closed_loop(rows, held, policy, closed_cfg, data, operator_reference=operator_reference,
                             device=device, progress=progress)
    metrics = assemble_metrics(policy, rows, held, offline_rows, closed.info)
    metrics['machine_decoding'] = decoding.summary() if decoding is not None else None
    return write_outputs(out, metrics, offline, closed, held.machine, report=report, wall_start=wall)


# ----------------------------------------------------------------------------------------------------------
# stages


def load_policy(checkpoint: str | Path | Sequence[str | Path], task: str | None = None,
                device: str = 'cpu') -> Policy:
    """The checkpoints stage: load the (first) checkpoint, its task (checked against ``task``) and the members
    averaged with it (every file of a run of ``--members``, and further checkpoints given)."""
    paths = [checkpoint] if isinstance(checkpoint, (str, Path)) else list(checkpoint)
    if not paths:
        raise EvalError('checkpoint: none given')
    files = [f for p in paths for f in _run_files(p)]  # a run of --members stands for all its members
    ckpt = load_checkpoint(files[0], device=device)
    task = _resolve_task(ckpt, task)
    members = tuple(_member(f, ckpt, task, device) for f in files[1:])
    cfg = ckpt.config
    expected_mode = TASK_ACTION_MODE[task]
    if cfg.action_mode != expected_mode:
        _note(f'{files[0]}: action_mode {cfg.action_mode!r} differs from task {task}\'s {expected_mode!r}; '
              f'evaluating as {cfg.action_mode!r}')
    return Policy(Path(paths[0]), files[0], ckpt, task, members)


def build_rows(policy: Policy, *, baselines: bool = False, baseline_chunk1: str | Path | None = None,
               executions: Sequence[str] = (), act_execution: str | None = None,
               device: str = 'cpu') -> list[Row]:
    """The rows stage: the checkpoint as configured ('act'; with ``baselines`` plain ACT, its configuration if that
    differs, ensembling off and ``default_change``), the chunk-1 baseline and one row per execution spec.
    ``act_execution``: the 'act' row runs this execution spec instead (not with ``baselines``)."""
    ckpt, members, cfg = policy.checkpoint, policy.members, policy.checkpoint.config
    act = f'ACT (average of {1 + len(members)})' if members else 'ACT'
    # with --baselines 'act' is plain ACT (its ensembling weights, ACT_M); a config that executes otherwise gets
    # its own row next to it
    rows = [Row('act', act, ckpt, Execution('ensemble', m=ACT_M) if baselines else Execution('config'), members)]
    if act_execution:
        if baselines:
            raise EvalError('act_execution: not with baselines (their act row is plain ACT)')
        spec = parse_execution(act_execution)
        spec.build(cfg.chunk_size, cfg.temporal_ensemble_m, cfg.temporal_ensemble_mode)  # checks the horizon
        rows = [Row('act', f'{act}, {spec.spec}', ckpt, spec, members)]
    specs = [parse_execution(s) for s in executions]
    if baselines:
        if (cfg.temporal_ensemble_mode, cfg.temporal_ensemble_m) != ('ensemble', ACT_M):
            rows.append(Row('act_config', f'{act}, as configured', ckpt, Execution('config'), members))
        rows.append(Row('act_no_ensembling', f'{act}, ensembling off', ckpt, Execution('off'), members))
        specs = [default_change(cfg.chunk_size), *specs]
    if baseline_chunk1 is not None:
        c1_path = resolve_checkpoint(baseline_chunk1)
        wanted = {name: getattr(cfg, name) for name in INPUT_FIELDS}
        c1 = load_checkpoint(c1_path, expected={**wanted, 'chunk_size': 1}, device=device)
        c1_task = c1.extra.get('task')
        if c1_task is not None and c1_task != policy.task:
            raise EvalError(f'{c1_path}: chunk-1 baseline was trained for task {c1_task!r}, not {policy.task!r}')
        rows.append(Row('bc_chunk1', 'BC, chunk 1', c1, Execution('config')))
    for spec in specs:
        spec.build(cfg.chunk_size, cfg.temporal_ensemble_m, cfg.temporal_ensemble_mode)  # checks the horizon
        name = f'act_{spec.slug}'
        if name not in {r.name for r in rows}:
            rows.append(Row(name, f'{act}, {spec.spec}', ckpt, spec, members))
    return rows


def load_held_out(data: str | Path | Sequence[str | Path], policy: Policy, episode: str | None = None,
                  valve_model: str | Path | None = None) -> HeldOut:
    """The data stage: the offline episode (the trainer's held-out bag unless ``episode``) loaded as the policy
    sees it, the training bags, the machine and the valve model that integrates the offline joints."""
    ckpt, cfg, task = policy.checkpoint, policy.checkpoint.config, policy.task
    bags = bagio.bag_paths(data)
    held, train_bags, seen = _held_out(bags, ckpt, episode, policy.members)
    try:
        arrays = load_episode_arrays(held, cfg, min_steps=2, task=task)
    except DatasetError as exc:
        raise EvalError(f'{policy.path}: the policy (task {task}, streams {list(cfg.image_streams)}, action_mode '
                        f'{cfg.action_mode}) does not fit the data: {exc}') from exc
    if len(arrays) < 16:
        raise EvalError(f'{held}: {len(arrays)} steps; the offline protocol needs at least 16 (spectra)')
    light = bagio.load_episode(held, topics=[schema.JOINT_STATES, schema.VALVE_CMD,
                                             schema.IMAGE_TOPICS[cfg.image_streams[0]]])
    machine = load_excavator()
    model, model_name, dt = None, None, CONTROL_PERIOD_S
    if cfg.action_mode == 'valve':
        model, model_name = _valve_model(valve_model)
        dt = model.dt
    step = float(np.median(np.diff(light.t)))
    if abs(step - dt) > 0.2 * dt:
        raise EvalError(f'{held}: joint states every {step:.3f} s; the protocol integrates at {dt} s steps')
    recorded_size = tuple(int(v) for v in light.images[cfg.image_streams[0]][0].shape[:2])
    return HeldOut(bags, held, train_bags, seen, arrays, cfg.action_mode, light, machine, model, model_name, dt,
                   recorded_size)


def run_offline(rows: Sequence[Row], held: HeldOut, device: str = 'cpu',
                progress: bool = False) -> tuple[dict[str, OfflineResult], dict[str, dict[str, Any]]]:
    """The offline protocol of every row on the held-out episode -> (results, metrics) by row name."""
    arrays = held.arrays
    results: dict[str, OfflineResult] = {}
    metrics: dict[str, dict[str, Any]] = {}
    for row in rows:
        runner = row.runner(device)
        runner.predict_chunk(arrays.joints[0], held.first_images)  # warm-up: the first call's set-up is not timed
        res = offline_protocol(runner, arrays.joints, arrays.actions, arrays.images, arrays.streams,
                               held.action_mode, held.valve_model, held.machine, held.dt)
        results[row.name] = res
        metrics[row.name] = offline_metrics(res, row.checkpoint.normalizer, held.machine)
        if progress:
            m = metrics[row.name]
            _note(f'offline {row.name}: action L1 {m["action_l1_normalised"]:.3f} (normalised), joint RMSE '
                  f'{m["joint_rmse_mean_rad"]:.3f} rad, >1 Hz spectral error {m["hf_spectral_error_mean"]:.3f}')
    return results, metrics


def run_closed_loop(rows: Sequence[Row], held: HeldOut, policy: Policy, closed_cfg: ClosedLoopConfig,
                    data: str | Path | Sequence[str | Path], *, operator_reference: bool = True, device: str = 'cpu',
                    progress: bool = False) -> ClosedLoopResult:
    """The closed loop of every row from ``closed_cfg.episodes`` start states (none a training episode's seed),
    the scripted operator from the same states, and the metrics of each."""
    cfg = policy.checkpoint.config
    result = ClosedLoopResult({}, {'config': _plain(closed_cfg)}, held.demo_valves)
    closed_metrics: dict[str, dict[str, Any]] = {}
    if closed_cfg.episodes > 0:
        train_first, train_valves, train_seeds = _training_starts(held.train_bags, data)
        result.demo_valves = [v for v in train_valves if len(v) >= 16] + result.demo_valves
        collide = sorted(set(train_seeds) & {closed_cfg.seed(i) for i in range(closed_cfg.episodes)})
        if collide:
            raise EvalError(f'closed loop: seeds {collide[:5]} were used to generate the training data '
                            f'(generate.json); choose another seed_base')
        loop = ClosedLoop(policy.task, closed_cfg, cfg.image_streams, cfg.action_mode,
                          (cfg.image_height, cfg.image_width))
        result.info['start_states'] = _start_states(loop.start_joints(), train_first, train_seeds, closed_cfg)
        result.info['render_resolution'] = list(loop.resolution)
        result.info['max_steps'] = loop.max_steps
        for row in rows:
            runner = row.runner(device)
            runner.predict_chunk(held.arrays.joints[0], held.first_images)  # warm-up, as offline
            eps = loop.run(runner, progress=progress, desc=f'closed loop {row.name}')
            result.episodes[row.name] = eps
            closed_metrics[row.name] = closed_loop_metrics(eps, result.demo_valves)
            if progress:
                m = closed_metrics[row.name]
                _note(f'closed loop {row.name}: {m["successes"]}/{m["episodes"]} successes')
        if operator_reference:
            refs = [loop.operator_reference(i) for i in range(closed_cfg.episodes)]
            ok = sum(r['success'] for r in refs)
            result.info['operator_reference'] = {
                'episodes': len(refs), 'successes': ok, 'success_rate': ok / len(refs),
                'mean_steps': float(np.mean([r['steps'] for r in refs])),
                'failures': [{'index': r['index'], 'detail': r['detail']} for r in refs if not r['success']]}
            result.operator_valves = [r['valves'] for r in refs]
    result.info['rows'] = closed_metrics
    return result


def assemble_metrics(policy: Policy, rows: Sequence[Row], held: HeldOut, offline: dict[str, dict[str, Any]],
                     closed_info: dict[str, Any]) -> dict[str, Any]:
    """The metrics of the evaluation (what ``eval_metrics.json`` holds, less the files and the wall time)."""
    ckpt, cfg = policy.checkpoint, policy.checkpoint.config
    unit = 'counts' if cfg.action_mode == 'valve' else 'rad'
    metrics: dict[str, Any] = {
        'format': FORMAT, 'task': policy.task, 'checkpoint': str(policy.path),
        'checkpoints': policy.paths, 'checkpoint_step': ckpt.step,
        'checkpoint_revision': ckpt.revision, 'data': [str(b) for b in held.bags],
        'held_out_episode': held.episode.name,
        'held_out_seen_in_training': held.seen, 'train_episodes': [b.name for b in held.train_bags],
        'image_streams': list(cfg.image_streams), 'image_size': [cfg.image_height, cfg.image_width],
        'recorded_image_size': list(held.recorded_size), 'action_mode': cfg.action_mode, 'action_unit': unit,
        'joints': list(JOINT_NAMES), 'chunk_size': cfg.chunk_size, 'dt_s': held.dt,
        'valve_model': held.valve_model_name, 'hf_cutoff_hz': HF_CUTOFF_HZ,
        'rows': [{'name': r.name, 'label': r.label, 'checkpoint': str(r.checkpoint.path), 'execution': r.execution.spec,
                  'members': [str(r.checkpoint.path), *(str(m.path) for m in r.members)],
                  'description': r.describe(), 'chunk_size': r.checkpoint.config.chunk_size} for r in rows],
        'offline': offline,
        'closed_loop': closed_info,
    }
    metrics['table'] = _table(metrics)
    metrics['hf_change'] = _hf_change(metrics)
    return metrics


def write_outputs(out: Path, metrics: dict[str, Any], offline: dict[str, OfflineResult], closed: ClosedLoopResult,
                  machine: Any, *, report: bool = True, wall_start: float | None = None) -> dict[str, Any]:
    """``eval_metrics.json`` (and with ``report`` the figures and ``report.html``) in ``out`` -> the metrics as
    written (plain JSON data: NaN -> None), with the files and the wall time since ``wall_start``."""
    out.mkdir(parents=True, exist_ok=True)
    files = {'metrics': str(out / METRICS_FILE)}
    if report:
        files.update(report_module.write_all(out, metrics, offline, closed.episodes, closed.demo_valves,
                                             closed.operator_valves, machine))
    metrics['files'] = files
    metrics['wall_time_s'] = time.perf_counter() - wall_start if wall_start is not None else math.nan
    metrics = json_safe(metrics)
    (out / METRICS_FILE).write_text(json.dumps(metrics, indent=2) + '\n')
    if report:
        report_module.write_html(out / 'report.html', metrics, out)
    return metrics


# ----------------------------------------------------------------------------------------------------------
# metrics of one row


def offline_metrics(res: OfflineResult, normalizer: Any, machine: Any) -> dict[str, Any]:
    """The offline metrics of one row: action errors, joint and bucket-tip errors, > 1 Hz errors, step times."""
    sig = signal_metrics(res.actions, res.demo_actions)
    l1_normalized = normalized_l1(res.actions, res.demo_actions, normalizer)
    joint_rmse = np.sqrt(np.mean((res.joints - res.demo_joints) ** 2, axis=0))
    ref_rmse = np.sqrt(np.mean((res.reference_joints - res.demo_joints) ** 2, axis=0))
    tip = kinematics.bucket_tip(machine, res.joints)
    tip_demo = kinematics.bucket_tip(machine, res.demo_joints)
    tip_err = np.linalg.norm(tip - tip_demo, axis=1)
    step = percentiles_ms(res.step_s)
    return {
        'steps': int(len(res.t)), 'queries': int(res.queried.sum()),
        'action_l1': _per_joint(sig['l1']), 'action_rmse': _per_joint(sig['rmse']),
        'action_l1_normalised': l1_normalized,
        'joint_rmse_rad': _per_joint(joint_rmse), 'joint_rmse_mean_rad': float(joint_rmse.mean()),
        'reference_joint_rmse_rad': _per_joint(ref_rmse), 'reference_joint_rmse_mean_rad': float(ref_rmse.mean()),
        'tip_error_mean_m': float(tip_err.mean()), 'tip_error_final_m': float(tip_err[-1]),
        'hf_spectral_error': _per_joint(sig['hf_spectral_error']),
        'hf_spectral_error_mean': nanmean(sig['hf_spectral_error']),
        'hf_power_ratio': _per_joint(sig['hf_power_ratio']),
        'hf_tracking_error': _per_joint(sig['hf_tracking_error']),
        'hf_tracking_error_mean': nanmean(sig['hf_tracking_error']),
        'hf_rmse': _per_joint(sig['hf_rmse']), 'demo_hf_rms': _per_joint(sig['demo_hf_rms']),
        'pred_hf_rms': _per_joint(sig['pred_hf_rms']),
        'policy_step': {**step, 'period_ratio_p99': step['p99_ms'] / 100.0},
    }


def closed_loop_metrics(eps: list[ClosedLoopEpisode], demo_valves: list[Any]) -> dict[str, Any]:
    """The closed-loop metrics of one row: successes (Wilson interval), ends, errors, valve spectra, step times."""
    n = len(eps)
    ok = sum(e.success for e in eps)
    lo, hi = wilson_interval(ok, n)
    out: dict[str, Any] = {
        'episodes': n, 'successes': ok, 'success_rate': ok / n if n else math.nan, 'success_ci95': [lo, hi],
        'mean_steps': float(np.mean([e.steps for e in eps])),
        'mean_done_step': nanmean([e.done_step for e in eps if e.done_step is not None]),
        'reasons': {r: sum(e.reason == r for e in eps) for r in ('still', 'step_limit')},
        'tip_error_mean_m': nanmean([e.tip_error for e in eps]),
        'dumped_mean_m3': float(np.mean([e.dumped for e in eps])),
    }
    long_eps = [e.valves for e in eps if len(e.valves) >= 16]
    if long_eps and demo_valves:
        seg = min(WELCH_SEGMENT, min(len(v) for v in long_eps + demo_valves))
        freqs, p_pol = mean_psd(long_eps, segment=seg)
        _, p_demo = mean_psd(demo_valves, segment=seg)
        pm = psd_metrics(freqs, p_pol, p_demo)
        per_ep = [nanmean(psd_metrics(freqs, psd(v, segment=seg)[1], p_demo)['hf_spectral_error']) for v in long_eps]
        out.update({'valve_hf_spectral_error': _per_joint(pm['hf_spectral_error']),
                    'valve_hf_spectral_error_mean': nanmean(pm['hf_spectral_error']),
                    'valve_hf_power_ratio': _per_joint(pm['hf_power_ratio']),
                    'episode_valve_hf_spectral_error_mean': nanmean(per_ep),
                    'episode_valve_hf_spectral_error_sem': float(np.std(per_ep) / math.sqrt(len(per_ep)))
                    if len(per_ep) > 1 else math.nan})
    step = percentiles_ms(np.concatenate([e.step_s for e in eps]) if eps else [])
    out['policy_step'] = {**step, 'period_ratio_p99': step['p99_ms'] / 100.0}
    out['near_tolerance'] = near_tolerance(eps)
    out['episodes_detail'] = [e.summary() for e in eps]
    return out


#: ``near_tolerance``'s band: episodes whose criterion margin is within 10 % of the tolerance (0.03 m of a 0.3 m
#: tip tolerance, 0.05 m^3 of the 0.5 m^3 dump)
NEAR_MARGIN = 0.1


def near_tolerance(eps: list[ClosedLoopEpisode], band: float = NEAR_MARGIN) -> dict[str, Any]:
    """The episodes that ended within ``band`` of their criterion (``|margin| < band``, margins of
    ``exact.operators.criteria.margin``) and the range of success counts they span: a model (or machine) error of
    that size flips any of them, so the count lies anywhere in ``count_range``."""
    near = [e for e in eps if abs(e.margin) < band]  # NaN margins (no criterion) are never near
    ok, s = sum(e.success for e in eps), sum(e.success for e in near)
    return {'band': band, 'episodes': len(near), 'successes': s, 'failures': len(near) - s,
            'count_range': [ok - s, ok + len(near) - s]}


def format_table(metrics: dict[str, Any]) -> str:
    """The comparison as a text table (what ``exact eval`` prints)."""
    head = (f'{"row":<24}{"L1 (norm)":>10}{"joint RMSE":>11}{">1Hz spec":>10}{">1Hz track":>11}{"success":>9}'
            f'{"CL >1Hz spec":>13}{"step p50/p99 [ms]":>19}')
    more = len(metrics.get('checkpoints', [])) - 1
    name = metrics['checkpoint'] + (f' averaged with {more} more' if more > 0 else '')
    lines = [f'{metrics["task"]}: {name} on {metrics["held_out_episode"]} (offline) and '
             f'{metrics["closed_loop"]["config"]["episodes"]} start states (closed loop)', head]
    for r in metrics['table']:
        ok = '-' if r['success_rate'] is None else f'{r["successes"]}/{r["episodes"]}'
        lines.append(f'{r["name"]:<24}{_fmt(r["action_l1_normalised"]):>10}{_fmt(r["joint_rmse_mean_rad"]):>11}'
                     f'{_fmt(r["hf_spectral_error_mean"]):>10}{_fmt(r["hf_tracking_error_mean"]):>11}{ok:>9}'
                     f'{_fmt(r["closed_valve_hf_spectral_error_mean"]):>13}'
                     f'{_fmt(r["step_p50_ms"], 1):>10}/{_fmt(r["step_p99_ms"], 1):<8}')
    ref = metrics['closed_loop'].get('operator_reference')
    if ref:
        ok = f'{ref["successes"]}/{ref["episodes"]}'
        lines.append(f'{"scripted operator":<24}{"":>42}{ok:>9}')
    return '\n'.join(lines)


def default_change(chunk_size: int) -> Execution:
    """The execution ``--baselines`` compares with plain ACT: horizon round(chunk_size * DEFAULT_CHANGE_FRACTION),
    at least 2 (1 would be ACT itself) and at most chunk_size."""
    return Execution('horizon', horizon=min(chunk_size, max(2, round(chunk_size * DEFAULT_CHANGE_FRACTION))))


def resolve_checkpoint(path: str | Path) -> Path:
    """A run directory -> its ``checkpoint.pt`` (the final weights; ``best.pt`` was selected on the very episode
    the offline protocol replays); a file is returned as it is; a run of several members is refused (one
    checkpoint is wanted: the chunk-1 baseline)."""
    files = _run_files(path)
    if len(files) > 1:
        raise EvalError(f'{path}: a run of {len(files)} members; one checkpoint is needed here')
    return files[0]


# ----------------------------------------------------------------------------------------------------------
# helpers
def _resolve_task(ckpt: Checkpoint, task: str | None) -> str:
    have = ckpt.extra.get('task')
    if task is None and have is None:
        raise EvalError(f'{ckpt.path}: the checkpoint records no task (not written by exact train?); give --task')
    if task is not None and have is not None and task != have:
        raise EvalError(f'{ckpt.path}: checkpoint was trained for task {have!r}, not {task!r}')
    task = task or have
    if task not in TASKS:
        raise EvalError(f'{ckpt.path}: unknown task {task!r}; known: {list(TASKS)}')
    return task


def _run_files(path: str | Path) -> list[Path]:
    try:
        return run_checkpoints(path)
    except CheckpointError as exc:
        raise EvalError(str(exc)) from exc


def _member(path: Path, first: Checkpoint, task: str, device: str) -> Checkpoint:
    """Load a further member of an averaged policy; it must be of ``task`` and fit ``first`` (AVERAGE_SHARED)."""
    member = load_checkpoint(path, device=device)
    _resolve_task(member, task)
    diffs = [f'{f} {getattr(member.config, f)!r} (first: {getattr(first.config, f)!r})' for f in AVERAGE_SHARED
             if getattr(member.config, f) != getattr(first.config, f)]
    if diffs:
        raise EvalError(f'{path}: cannot be averaged with {first.path}: ' + '; '.join(diffs))
    return member


def _held_out(bags: list[Path], ckpt: Checkpoint, episode: str | None,
              members: Sequence[Checkpoint] = ()) -> tuple[Path, list[Path], bool]:
    """(offline bag, training bags, whether the offline bag was among the training episodes of the checkpoint
    or of any member averaged with it)."""
    names = [b.name for b in bags]
    trained = list(ckpt.extra.get('train_episodes') or [])
    for m in members:
        trained += [n for n in (m.extra.get('train_episodes') or []) if n not in trained]
    if episode is None and ckpt.extra.get('val_episode') in names:
        episode = ckpt.extra['val_episode']
    elif episode is None and ckpt.extra.get('val_episode') is not None:
        _note(f'{ckpt.path}: held-out episode {ckpt.extra["val_episode"]!r} is not in the data; using the '
              'trainer\'s rule (the last bag by name)')
    if len(bags) == 1:
        if episode is not None and Path(episode).name != bags[0].name:
            raise EvalError(f'episode: no bag named {episode!r}; episodes: {names}')
        held, train = bags[0], []
    else:
        train, held = split_episodes(bags, episode)
    seen = seen_in_training(held, [ckpt, *members])
    if trained:
        train = [b for b in bags if b.name in trained]
    return held, train, seen


def seen_in_training(bag: Path, ckpts: Sequence[Checkpoint]) -> bool:
    """Whether ``bag`` was a training episode of any of ``ckpts`` (a checkpoint and the members averaged with it),
    said on stderr either way it matters. A checkpoint that records its episodes' content digests
    (``train_episode_digests``) is matched by content, so a renamed copy is caught and a fresh bag that only shares
    a training episode's name is not; one from before the digests is matched by name."""
    digests = {d: c for c in ckpts for d in (c.extra.get('train_episode_digests') or {}).values()}
    by_name = [c for c in ckpts if bag.name in (c.extra.get('train_episodes') or [])]
    if not digests and not by_name:
        return False
    digest = bagio.bag_digest(bag) if any(c.extra.get('train_episode_digests') for c in ckpts) else None
    if digest in digests:
        _note(f'{bag.name}: this episode was used for TRAINING {digests[digest].path} (same content, digest '
              f'{digest}); the offline numbers are not a test')
        return True
    old = [c for c in by_name if not c.extra.get('train_episode_digests')]
    if old:
        _note(f'{bag.name}: this episode was used for TRAINING {old[0].path} (by name: that checkpoint records no '
              'episode digests, so a fresh bag of the same name is flagged too); the offline numbers are not a test')
        return True
    if by_name:
        _note(f'{bag.name}: shares its name with a training episode of {by_name[0].path} but not its content '
              f'(digest {digest}): evaluated as unseen')
    return False


def _valve_model(spec: str | Path | None) -> tuple[Any, str]:
    spec = DEFAULT_VALVE_MODEL if spec is None else spec
    p = Path(spec)
    path = p if p.is_file() else plant_path(str(spec))
    return load_model(path), str(path)


def _training_starts(train_bags: list[Path], data: Any) -> tuple[Any, list[Any], list[int]]:
    """First joints (n, N_JOINTS) and valve sequences of the training bags, and the seeds in the data's
    generate.json."""
    first, valves = [], []
    for bag in train_bags:
        ep = bagio.load_episode(bag, topics=[schema.JOINT_STATES, schema.VALVE_CMD])
        first.append(ep.joints[0])
        if ep.valve is not None:
            valves.append(ep.valve[np.all(np.isfinite(ep.valve), axis=1)])
    seeds: list[int] = []
    dirs = {b.parent for b in train_bags}
    for item in [data] if isinstance(data, (str, Path)) else list(data):
        if Path(item).is_dir():
            dirs.add(Path(item))
    for d in sorted(dirs):
        meta = d / 'generate.json'
        if meta.is_file():
            try:
                seeds += [int(e['seed']) for e in json.loads(meta.read_text()).get('episodes', [])]
            except (ValueError, KeyError, TypeError) as exc:
                raise ConfigError(f'{meta}: cannot read the episode seeds: {exc}') from exc
    return np.array(first).reshape(-1, N_JOINTS), valves, seeds


def _table(metrics: dict[str, Any]) -> list[dict[str, Any]]:
    """One record per row: the headline numbers of both protocols."""
    table = []
    for row in metrics['rows']:
        off = metrics['offline'][row['name']]
        cl = metrics['closed_loop']['rows'].get(row['name'], {})
        table.append({
            'name': row['name'], 'label': row['label'], 'execution': row['description'],
            'action_l1_normalised': off['action_l1_normalised'], 'joint_rmse_mean_rad': off['joint_rmse_mean_rad'],
            'tip_error_mean_m': off['tip_error_mean_m'], 'hf_tracking_error_mean': off['hf_tracking_error_mean'],
            'hf_spectral_error_mean': off['hf_spectral_error_mean'],
            'success_rate': cl.get('success_rate'), 'successes': cl.get('successes'), 'episodes': cl.get('episodes'),
            'success_ci95': cl.get('success_ci95'),
            'closed_valve_hf_spectral_error_mean': cl.get('valve_hf_spectral_error_mean'),
            'step_p50_ms': off['policy_step']['p50_ms'], 'step_p99_ms': off['policy_step']['p99_ms'],
        })
    return table


def _hf_change(metrics: dict[str, Any]) -> dict[str, Any]:
    """Every other row against plain ACT ('act'): the > 1 Hz errors side by side, and their relative change
    (value / ACT's - 1; negative = lower error than ACT)."""
    base_off = metrics['offline']['act']
    base_cl = metrics['closed_loop']['rows'].get('act', {})
    out: dict[str, Any] = {'baseline': 'act', 'rows': {}}
    for row in metrics['rows']:
        if row['name'] == 'act':
            continue
        off = metrics['offline'][row['name']]
        cl = metrics['closed_loop']['rows'].get(row['name'], {})
        entry: dict[str, Any] = {}
        for key in ('hf_spectral_error', 'hf_tracking_error'):
            value, base = off[f'{key}_mean'], base_off[f'{key}_mean']
            entry.update({f'offline_{key}': value, f'act_offline_{key}': base,
                          f'offline_{key}_change': _rel(value, base)})
        value, base = cl.get('valve_hf_spectral_error_mean'), base_cl.get('valve_hf_spectral_error_mean')
        if value is not None and base is not None:
            entry.update({'closed_valve_hf_spectral_error': value, 'act_closed_valve_hf_spectral_error': base,
                          'closed_valve_hf_spectral_error_change': _rel(value, base)})
        out['rows'][row['name']] = entry
    return out


def _per_joint(values: Any) -> dict[str, float]:
    return {name: float(v) for name, v in zip(JOINT_NAMES, list(values))}


def _rel(value: float | None, base: float | None) -> float:
    if value is None or base is None or not math.isfinite(value) or not math.isfinite(base) or base == 0:
        return math.nan
    return value / base - 1.0


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '-'
    return f'{value:.{digits}f}'


def _plain(obj: Any) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(obj).items()}


def _note(text: str) -> None:
    print(f'exact eval: {text}', file=sys.stderr)


def _start_states(starts: np.ndarray, train_first: np.ndarray, train_seeds: list[int],
                  closed_cfg: ClosedLoopConfig) -> dict[str, Any]:
    """How far the closed-loop start states lie from the training episodes' (seeds checked, joint distances)."""
    if len(train_first):
        dist = np.linalg.norm(starts[:, None, :] - train_first[None, :, :], axis=2).min(axis=1)
    else:
        dist = np.full(len(starts), math.nan)
    return {
        'seeds': [closed_cfg.seed(0), closed_cfg.seed(closed_cfg.episodes - 1)],
        'training_seeds_checked': len(train_seeds), 'training_starts_compared': int(len(train_first)),
        'min_joint_distance_to_training_start_rad': nanmean([dist.min()]) if len(dist) else math.nan,
        'median_joint_distance_to_training_start_rad': float(np.median(dist)) if len(dist) else math.nan}


__all__ = ['ACT_M', 'DEFAULT_CHANGE_FRACTION', 'DEFAULT_VALVE_MODEL', 'FORMAT', 'METRICS_FILE', 'ClosedLoopResult',
           'EvalError', 'HeldOut', 'Policy', 'Row', 'assemble_metrics', 'build_rows', 'closed_loop_metrics',
           'default_change', 'evaluate', 'format_table', 'load_held_out', 'load_policy', 'offline_metrics',
           'resolve_checkpoint', 'run_closed_loop', 'run_offline', 'write_outputs']
