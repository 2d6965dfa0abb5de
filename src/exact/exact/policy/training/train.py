"""Train an ACT policy on demonstration bags (one bag per episode), in one process or data-parallel (DDP).

``train`` runs the stages of a run, each a function of its own: the configuration (``plan_run``: config file,
task, resume checks), the processes (``setup_process``: threads, determinism, seeds), the data (``load_data``),
the model and optimiser (``build_model``), the optimisation loop (``train_loop``) and the metrics
(``train_metrics``). The command line is ``exact.policy.training.cli`` (``exact train``).

One bag per episode (:mod:`exact.data.schema`); the last bag in sorted order (or ``--val-episode``) is held
out and its validation L1 (normalised, z = 0, eval mode) is measured every ``--val-every`` steps. The task sets
the image streams and the action mode (``exact.policy.training.dataset.resolve_task_config``).

RUN/ receives ``checkpoint.pt`` (latest: weights, optimizer state, step, loss history; resumable), ``best.pt``
(lowest validation L1), ``checkpoints/step_*.pt`` (the last ``keep_checkpoints``), ``train_log.csv`` and
``tensorboard/`` (every step's losses and learning rates, every validation: :mod:`exact.policy.training.log`),
``loss_curve.png``, ``metrics.json`` and ``config.yaml`` (the configuration used, ``overrides`` applied).
The log and ``metrics.json`` say which topic each episode's actions came from (``action_topics``,
``episode_action_topics``) and which bags had duplicated messages dropped (``duplicates_dropped``).

Reproducibility: python, numpy and torch are seeded from ``seed``; the initial weights come from
``torch.manual_seed(seed)``; batch order from ``DistributedSampler(seed=seed)`` epoch by epoch; and the torch
generator is re-seeded at every step from (seed, step, rank), so the dropout and CVAE noise of step s do not
depend on what ran before. A run resumed at step s therefore repeats the uninterrupted run exactly (bitwise on
CPU with the same thread count; on CUDA add ``--deterministic``).

Data parallel: under ``torchrun`` (WORLD_SIZE > 1) every process loads the data, joins the process group
(nccl on CUDA, gloo on CPU), samples its own shard with ``DistributedSampler`` and steps with batch
``batch_size`` (per process: the global batch is world_size x batch_size); DDP averages the gradients. Every
rank builds the same initial weights from the seed (and DDP broadcasts rank 0's anyway); only rank 0 validates,
writes files and shows the progress bar. At the end the ranks compare SHA-256 digests of their weights
(``metrics.json``: ``ranks_in_sync``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import random
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from matplotlib.figure import Figure
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data.distributed import DistributedSampler
from tqdm import tqdm

from exact.config import ConfigError
from exact.data import bagio
from exact.jsonutil import json_safe
from exact.policy.checkpoint import Checkpoint, CheckpointError, load_checkpoint, save_checkpoint, source_revision
from exact.policy.config import PolicyConfig, load_policy_config, save_policy_config
from exact.policy.model.act import ACT, build_act, build_optimizer
from exact.policy.normalize import images_to_tensor
from exact.policy.training.augment import random_shift, state_noise
from exact.policy.training.dataset import (
    EpisodeDataset,
    check_task,
    data_log_lines,
    data_summary,
    load_all,
    resolve_task_config,
    split_episodes,
)
from exact.policy.training.log import TrainLog, keep_checkpoint

#: Steps averaged for the "final" training losses of metrics.json.
FINAL_WINDOW = 50
#: Samples per forward pass during validation (at least the training batch size).
VAL_BATCH = 64
#: Config fields a resumed run may change (everything else must equal the checkpoint's).
RESUME_MUTABLE = ('training_steps', 'device')


@dataclasses.dataclass
class TrainResult:
    """What ``train`` produced (on rank 0; other ranks get the same paths and their own metrics)."""

    out_dir: Path
    checkpoint: Path
    best: Path | None
    metrics: dict[str, Any]


@dataclasses.dataclass
class RunPlan:
    """The configuration stage: what the run does (``plan_run``)."""

    cfg: PolicyConfig
    notes: list[str]
    start_step: int
    total_steps: int
    val_every: int
    checkpoint_every: int
    resume: str | Path | None = None
    keep_checkpoints: int = 3
    tensorboard: bool = True


@dataclasses.dataclass
class TrainData:
    """The data stage: training and validation sets (``load_data``)."""

    train_set: EpisodeDataset
    val_set: EpisodeDataset
    info: dict[str, Any]  # ``dataset.data_summary``: action topics, duplicates dropped
    load_time: float


@dataclasses.dataclass
class ModelParts:
    """The model stage: the model, its optimiser and the module the loop calls (DDP-wrapped with several ranks)."""

    model: ACT
    optimizer: torch.optim.Optimizer
    net: torch.nn.Module
    initial_digests: list[str]


@dataclasses.dataclass
class History:
    """What a run carries across resumes: the loss history, the validation history and the best validation."""

    history: dict[str, list]
    val_history: dict[str, list]
    best_val: float = math.inf
    best_step: int = -1

    @classmethod
    def from_checkpoint(cls, ckpt: Checkpoint | None) -> History:
        extra = ckpt.extra if ckpt is not None else {}
        return cls(history={k: list(v) for k, v in extra.get('history', {}).items()} or
                   {'step': [], 'loss': [], 'l1': [], 'kl': []},
                   val_history={k: list(v) for k, v in extra.get('val_history', {}).items()} or {'step': [], 'l1': []},
                   best_val=float(extra.get('best_val_l1', math.inf)), best_step=int(extra.get('best_step', -1)))

    def extra(self) -> dict[str, Any]:
        return {'history': self.history, 'val_history': self.val_history, 'best_val_l1': self.best_val,
                'best_step': self.best_step}


@dataclasses.dataclass
class RunFiles:
    """Where a run writes, and what every checkpoint records besides the weights."""

    out_dir: Path
    info: dict[str, Any]  # task, episodes, seed, world size
    revision: str

    @property
    def checkpoint(self) -> Path:
        return self.out_dir / 'checkpoint.pt'

    @property
    def best(self) -> Path:
        return self.out_dir / 'best.pt'

    def save(self, path: Path, model: ACT, data: TrainData, step: int, optimizer: torch.optim.Optimizer | None,
             history: History) -> None:
        save_checkpoint(path, model, data.train_set.normalizer, step=step, optimizer=optimizer,
                        extra={**self.info, **history.extra()}, revision=self.revision)


def episode_record(data: TrainData) -> dict[str, Any]:
    """What a checkpoint records of its episodes: the names (the split a resumed run checks) and each bag's
    content digest (``bagio.bag_digest``), by which ``exact eval`` tells a training episode from a fresh bag that
    happens to share its name."""
    train, val = data.train_set, data.val_set
    return {'train_episodes': train.names, 'val_episode': val.names[0],
            'train_episode_digests': {e.name: bagio.bag_digest(e.path) for e in train.episodes},
            'val_episode_digest': bagio.bag_digest(val.episodes[0].path)}


@dataclasses.dataclass
class LoopResult:
    """What the optimisation loop measured."""

    batch_size: int
    step_time: float
    last_val: dict[str, Any]


@dataclasses.dataclass
class _Dist:
    rank: int = 0
    world: int = 1
    local_rank: int = 0
    created: bool = False

    @property
    def main(self) -> bool:
        return self.rank == 0


# ----------------------------------------------------------------------------------------------------------
# the run


def train(config: PolicyConfig | str | Path | None, task: str, data: str | Path | Sequence[str | Path],
          out_dir: str | Path, resume: str | Path | None = None, *, steps: int | None = None,
          val_episode: str | None = None, seed: int | None = None, streams: Sequence[str] | None = None,
          action_mode: str | None = None, val_every: int | None = None, checkpoint_every: int | None = None,
          threads: int | None = None, tolerance: float = 0.05, min_steps: int | None = None,
          deterministic: bool = False, progress: bool = True, overrides: dict[str, Any] | None = None,
          keep_checkpoints: int = 3, tensorboard: bool = True) -> TrainResult:
    """Train (or continue training) an ACT policy on the bags of ``data``; see the module docstring.

    Args:
        config: ``PolicyConfig``, a YAML path, or None with ``resume`` (take the checkpoint's).
        task: 'reach', 'dig_dump' or 'dig_dump_return' (sets streams and action mode, recorded in checkpoints).
        data: Bags and/or directories of bags.
        out_dir: Run directory (created). A directory that already holds ``checkpoint.pt`` needs ``resume``.
        resume: Checkpoint to continue from; its step, weights, optimizer state, normaliser and history are
            restored, and config, task, seed and episodes must agree with it.
        steps: Total optimisation steps (overrides ``training_steps``).
        val_episode: Held-out bag name (default: the last bag in sorted order; on resume: the checkpoint's).
        seed: Overrides ``config.seed``.
        streams, action_mode: Override the task's choice (``resolve_task_config``).
        val_every: Validation period [steps] (default ``clamp(steps // 20, 1, 1000)``).
        checkpoint_every: ``checkpoint.pt`` period [steps] (default ``val_every``); always written at the end.
        threads: torch CPU threads (default: available cores / processes on this machine).
        tolerance: Alignment tolerance of actions and frames [s].
        min_steps: Fewest steps per episode (default ``chunk_size``).
        deterministic: ``torch.use_deterministic_algorithms(True)`` (and cuDNN deterministic).
        progress: tqdm bars (rank 0 only).
        overrides: Config fields set over the config's (``exact train --set lr=3e-4``); checked as the file's.
        keep_checkpoints: How many of the latest periodic checkpoints stay in ``RUN/checkpoints`` (0: none).
        tensorboard: Write TensorBoard event files besides ``train_log.csv``.
    """
    wall_start = time.perf_counter()
    out_dir = Path(out_dir)
    plan, ckpt = plan_run(config, task, out_dir, resume, steps=steps, seed=seed, streams=streams,
                          action_mode=action_mode, val_every=val_every, checkpoint_every=checkpoint_every,
                          overrides=overrides)
    plan.keep_checkpoints, plan.tensorboard = int(keep_checkpoints), bool(tensorboard)
    dist_info = _init_distributed(plan.cfg)
    if dist_info.world > 1 and plan.cfg.device.startswith('cuda:'):
        plan.notes.append(f'device {plan.cfg.device} -> cuda (one GPU per process: cuda:{dist_info.local_rank})')
        plan.cfg = plan.cfg.replace(device='cuda')
    progress = progress and dist_info.main
    try:
        device = setup_process(plan.cfg, dist_info, threads, deterministic)
        if dist_info.main:
            for note in plan.notes:
                print(f'exact train: {note}', file=sys.stderr)
        train_data = load_data(plan.cfg, task, data, val_episode, ckpt, resume=resume, tolerance=tolerance,
                               min_steps=min_steps, progress=progress, log=dist_info.main)
        parts = build_model(plan.cfg, ckpt, device, dist_info)
        history = History.from_checkpoint(ckpt)
        del ckpt  # the weights and optimiser state live in the model and the optimiser now
        files = RunFiles(out_dir, {'task': task, **episode_record(train_data), 'seed': plan.cfg.seed,
                                   'world_size': dist_info.world},
                         source_revision() if dist_info.main else 'unknown')
        if dist_info.main:
            out_dir.mkdir(parents=True, exist_ok=True)
            save_policy_config(out_dir / 'config.yaml', plan.cfg)
        loop = train_loop(plan, train_data, parts, history, files, dist_info, device, task, progress)
        metrics = train_metrics(plan, train_data, parts, history, loop, dist_info, device, task,
                                revision=files.revision, wall_start=wall_start)
        if dist_info.main:
            (out_dir / 'metrics.json').write_text(json.dumps(json_safe(metrics), indent=2) + '\n')
        if not metrics['ranks_in_sync']:
            raise RuntimeError(f'data-parallel ranks diverged: weight digests {metrics["rank_weight_sha256"]} '
                               f'(initial {metrics["initial_weight_sha256"]})')
        return TrainResult(out_dir, files.checkpoint, files.best if files.best.exists() else None, metrics)
    finally:
        if dist_info.created:
            _end_process_group()


def _end_process_group() -> None:
    """Leave the data-parallel group together: a barrier first, so no rank tears gloo down while another still
    talks to it (seen as 'terminate called without an active exception' at a rank's exit under load)."""
    try:
        dist.barrier()
    except Exception as exc:  # noqa: BLE001 - a rank that failed already: leave anyway
        print(f'exact train: barrier before leaving the process group failed: {exc}', file=sys.stderr)
    dist.destroy_process_group()


# ----------------------------------------------------------------------------------------------------------
# stages


def plan_run(config: PolicyConfig | str | Path | None, task: str, out_dir: Path, resume: str | Path | None = None, *,
             steps: int | None = None, seed: int | None = None, streams: Sequence[str] | None = None,
             action_mode: str | None = None, val_every: int | None = None, checkpoint_every: int | None = None,
             overrides: dict[str, Any] | None = None) -> tuple[RunPlan, Checkpoint | None]:
    """The configuration stage: the config of the run (``overrides`` over the file's, the task's streams and
    action mode, ``seed``, ``steps``), its periods, and with ``resume`` the checkpoint, checked against what is
    given. -> (plan, checkpoint or None)."""
    check_task(task)
    ckpt = None
    if resume is not None:
        ckpt = load_checkpoint(resume, device='cpu')
        if overrides:
            config = apply_overrides(ckpt.config if config is None else config, overrides)
        cfg = _resume_config(ckpt, config, task, resume, seed=seed, streams=streams, action_mode=action_mode)
        notes = [f'resuming {resume} at step {ckpt.step}']
    else:
        if config is None:
            raise ValueError('train: config is required unless resuming')
        source = config if isinstance(config, PolicyConfig) else load_policy_config(config)
        cfg, notes = resolve_task_config(apply_overrides(source, overrides or {}), task, streams, action_mode)
        if seed is not None:
            cfg = cfg.replace(seed=seed)
        if (out_dir / 'checkpoint.pt').exists():
            raise ValueError(f'{out_dir}: holds a run already (checkpoint.pt); resume it with --resume '
                             f'{out_dir / "checkpoint.pt"} or choose another --out')
    if steps is not None:
        cfg = cfg.replace(training_steps=int(steps))
    total_steps = cfg.training_steps
    start_step = ckpt.step if ckpt is not None else 0
    if start_step >= total_steps:
        raise ValueError(f'{resume}: checkpoint is at step {start_step}, nothing to do for {total_steps} steps '
                         '(raise --steps)')
    val_every = int(val_every) if val_every else max(1, min(1000, total_steps // 20))
    checkpoint_every = int(checkpoint_every) if checkpoint_every else val_every
    if val_every < 1 or checkpoint_every < 1:
        raise ValueError('val_every and checkpoint_every must be >= 1')
    return RunPlan(cfg, notes, start_step, total_steps, val_every, checkpoint_every, resume), ckpt


def apply_overrides(cfg: PolicyConfig | str | Path, overrides: dict[str, Any]) -> PolicyConfig:
    """``cfg`` (or the config file) with ``overrides`` (field -> value, YAML-typed: ``{'lr': 3e-4}``) set; a
    ``ConfigError`` naming the field when it is unknown or its value does not fit."""
    cfg = cfg if isinstance(cfg, PolicyConfig) else load_policy_config(cfg)
    if not overrides:
        return cfg
    for key, value in overrides.items():  # one at a time: the error names the one that does not fit
        try:
            PolicyConfig.from_dict({**cfg.to_dict(), key: value}, where='')
        except ConfigError as exc:
            raise ConfigError(f'--set {key}={value!r}: {exc}') from exc
    return PolicyConfig.from_dict({**cfg.to_dict(), **overrides}, where='--set')


def setup_process(cfg: PolicyConfig, dist_info: _Dist, threads: int | None = None,
                  deterministic: bool = False) -> torch.device:
    """Threads (default: the cores of this machine / its processes), deterministic algorithms, the seeds of
    python, numpy and torch; -> the torch device."""
    local_world = int(os.environ.get('LOCAL_WORLD_SIZE', dist_info.world))
    if threads is None:
        threads = max(1, _available_cores() // max(1, local_world))
    torch.set_num_threads(int(threads))
    if deterministic:
        torch.use_deterministic_algorithms(True, warn_only=True)
        torch.backends.cudnn.deterministic = True
        torch.backends.cudnn.benchmark = False
        os.environ.setdefault('CUBLAS_WORKSPACE_CONFIG', ':4096:8')
    random.seed(cfg.seed)
    np.random.seed(cfg.seed % 2**32)
    torch.manual_seed(cfg.seed)
    return torch.device(cfg.device)


def load_data(cfg: PolicyConfig, task: str, data: str | Path | Sequence[str | Path], val_episode: str | None = None,
              ckpt: Checkpoint | None = None, *, resume: str | Path | None = None, tolerance: float = 0.05,
              min_steps: int | None = None, progress: bool = False, log: bool = True) -> TrainData:
    """The data stage: split the bags (a resumed run: the checkpoint's split, checked), load every episode, build
    the training set (its normaliser fitted, or the checkpoint's) and the validation set; ``log``: print what was
    loaded (rank 0)."""
    load_start = time.perf_counter()
    if ckpt is not None and val_episode is None:
        val_episode = ckpt.extra.get('val_episode')
    train_paths, val_path = split_episodes(data, val_episode)
    if ckpt is not None:
        want = list(ckpt.extra.get('train_episodes', []))
        have = [p.name for p in train_paths]
        if want != have:
            raise CheckpointError(f'{resume}: checkpoint was trained on episodes {want} (held out '
                                  f'{ckpt.extra.get("val_episode")!r}); the data gives {have} (held out '
                                  f'{val_path.name!r})')
    episodes = load_all(train_paths + [val_path], cfg, tolerance, min_steps, task, progress)
    data_info = data_summary(episodes)  # action topic of every episode, duplicates dropped
    if log:
        for line in data_log_lines(episodes):
            print(f'exact train: {line}', file=sys.stderr)
    train_set = EpisodeDataset(episodes[:-1], cfg, normalizer=ckpt.normalizer if ckpt is not None else None)
    val_set = EpisodeDataset(episodes[-1:], cfg, normalizer=train_set.normalizer)
    if cfg.drop_pauses and log:
        total = len(train_set) + train_set.dropped_pause_steps + train_set.trimmed_hold_steps
        print(f'exact train: drop_pauses: trained without {train_set.dropped_pause_steps} of {total} steps '
              f'(operator pauses); validation without {val_set.dropped_pause_steps}', file=sys.stderr)
    if cfg.final_hold_keep is not None and log:
        print(f'exact train: final_hold_keep {cfg.final_hold_keep}: trained without {train_set.trimmed_hold_steps} '
              f'steps of final holds; validation without {val_set.trimmed_hold_steps}', file=sys.stderr)
    return TrainData(train_set, val_set, data_info, time.perf_counter() - load_start)


def build_model(cfg: PolicyConfig, ckpt: Checkpoint | None, device: torch.device,
                dist_info: _Dist | None = None) -> ModelParts:
    """The model stage: initial weights from ``cfg.seed`` (or the checkpoint's), the optimiser (and its state),
    the loss as a module, wrapped in DDP with several ranks; the digests of every rank's initial weights."""
    dist_info = dist_info or _Dist()
    torch.manual_seed(cfg.seed)
    model = build_act(cfg)
    if ckpt is not None:
        model.load_state_dict(ckpt.model.state_dict())
    initial_digest = weight_digest(model)
    optimizer = build_optimizer(model, cfg)
    if ckpt is not None:
        optimizer.load_state_dict(ckpt.optimizer_state)
    net: torch.nn.Module = _LossModule(model)
    if dist_info.world > 1:
        # 1x1-conv weights (C, D, 1, 1) get gradients whose size-1 dims have other strides: same memory
        # layout, a spurious performance warning of the reducer
        warnings.filterwarnings('ignore', message='Grad strides do not match bucket view strides')
        net = DistributedDataParallel(net, device_ids=[dist_info.local_rank] if device.type == 'cuda' else None)
    return ModelParts(model, optimizer, net, _gather(initial_digest, dist_info))


def train_loop(plan: RunPlan, data: TrainData, parts: ModelParts, history: History, files: RunFiles,
               dist_info: _Dist, device: torch.device, task: str, progress: bool = False) -> LoopResult:
    """The optimisation loop from ``plan.start_step`` to ``plan.total_steps``: batches of the rank's shard, one
    seeded step each, validation, ``best.pt`` and ``checkpoint.pt`` on rank 0; an interrupted loop saves what it
    trained (resumable)."""
    cfg = plan.cfg
    sampler = DistributedSampler(data.train_set, num_replicas=dist_info.world, rank=dist_info.rank, shuffle=True,
                                 seed=cfg.seed, drop_last=False)
    per_rank = sampler.num_samples
    batch_size = min(cfg.batch_size, per_rank)
    if batch_size < cfg.batch_size and dist_info.main:
        print(f'exact train: only {per_rank} training samples per process; batch {batch_size} instead of '
              f'{cfg.batch_size}', file=sys.stderr)
    batches_per_epoch = per_rank // batch_size
    epoch, order = -1, []
    result = LoopResult(batch_size, 0.0, {})
    saved_step = plan.start_step
    parts.model.train()
    log = TrainLog(files.out_dir, action_unit(data.val_set), plan.start_step, plan.tensorboard) \
        if dist_info.main else None
    bar = tqdm(total=plan.total_steps, initial=plan.start_step, unit='step', desc=f'train {task}',
               disable=not progress, dynamic_ncols=True)
    try:
        for step in range(plan.start_step, plan.total_steps):
            t0 = time.perf_counter()
            e, j = divmod(step, batches_per_epoch)
            if e != epoch:
                sampler.set_epoch(e)
                epoch, order = e, list(sampler)
            batch = data.train_set.batch(order[j * batch_size:(j + 1) * batch_size])
            torch.manual_seed(step_seed(cfg.seed, step, dist_info.rank))
            terms = train_step(parts, batch, cfg, device, dist_info.world)
            loss, l1, kl = terms['loss'], terms['l1'], terms['kl']
            step_time = time.perf_counter() - t0
            result.step_time += step_time
            done = step + 1
            for key, value in (('step', done), ('loss', loss), ('l1', l1), ('kl', kl)):
                history.history[key].append(value)
            if not all(math.isfinite(v) for v in (loss, l1, kl)):
                raise FloatingPointError(f'step {done}: loss {loss}, L1 {l1}, KL {kl} (lower lr, set '
                                         'grad_clip_norm)')
            if dist_info.main:
                val = None
                if done % plan.val_every == 0 or done == plan.total_steps:
                    val = result.last_val = evaluate(parts.model, data.val_set, device,
                                                     max(VAL_BATCH, cfg.batch_size))
                    history.val_history['step'].append(done)
                    history.val_history['l1'].append(val['l1'])
                    if val['l1'] < history.best_val:
                        history.best_val, history.best_step = val['l1'], done
                        files.save(files.best, parts.model, data, done, None, history)
                log.step(done, terms, [g['lr'] for g in parts.optimizer.param_groups], step_time, val)
                if done % plan.checkpoint_every == 0 or done == plan.total_steps:
                    files.save(files.checkpoint, parts.model, data, done, parts.optimizer, history)
                    keep_checkpoint(files.checkpoint, done, plan.keep_checkpoints)
                    log.flush()
                    saved_step = done
                    plot_loss_curve(files.out_dir / 'loss_curve.png', history.history, history.val_history, task,
                                    cfg.kl_weight, cfg.action_loss)
                post = {'loss': f'{loss:.4f}', 'L1': f'{l1:.4f}', 'KL': f'{kl:.4f}'}
                if history.val_history['l1']:
                    post['val'] = f'{history.val_history["l1"][-1]:.4f}'
                bar.set_postfix(post, refresh=False)
            bar.update(1)
    except KeyboardInterrupt:
        done = len(history.history['step']) and history.history['step'][-1]
        if dist_info.main and done > saved_step:  # keep what was trained: resumable from here
            files.save(files.checkpoint, parts.model, data, done, parts.optimizer, history)
            print(f'exact train: interrupted; step {done} saved in {files.checkpoint} (continue with --resume)',
                  file=sys.stderr)
        raise
    finally:
        bar.close()
        if log is not None:
            log.close()
    return result


def train_step(parts: ModelParts, batch: dict[str, torch.Tensor], cfg: PolicyConfig, device: torch.device,
               world: int = 1) -> dict[str, float]:
    """One optimisation step on ``batch`` (augmented as configured; the caller seeds the generator) -> the terms of
    the step's loss (averaged over the ranks): 'loss', 'l1', 'kl', and 'l2' on L2 runs (``ACT.loss``)."""
    state = batch['state'].to(device, non_blocking=True)
    images = images_to_tensor(batch['images'].to(device, non_blocking=True))  # (B, N, 3, H, W) float
    if cfg.augment_shift:
        images = random_shift(images, cfg.augment_shift)
    if cfg.augment_state_noise:
        state = state_noise(state, cfg.augment_state_noise)
    actions = batch['actions'].to(device, non_blocking=True)
    pad = batch['action_is_pad'].to(device, non_blocking=True)
    terms = parts.net(state, images, actions, pad)
    parts.optimizer.zero_grad(set_to_none=True)
    terms['loss'].backward()
    if cfg.grad_clip_norm > 0:
        torch.nn.utils.clip_grad_norm_(parts.model.parameters(), cfg.grad_clip_norm)
    parts.optimizer.step()
    keys = [k for k in ('loss', 'l1', 'l2', 'kl') if k in terms]
    logged = torch.stack([terms[k].detach() for k in keys]).float()
    if world > 1:
        dist.all_reduce(logged)
        logged /= world
    return dict(zip(keys, (float(v) for v in logged.cpu())))


def train_metrics(plan: RunPlan, data: TrainData, parts: ModelParts, history: History, loop: LoopResult,
                  dist_info: _Dist, device: torch.device, task: str, *, revision: str,
                  wall_start: float) -> dict[str, Any]:
    """The metrics stage: what ``metrics.json`` holds (losses, validation, timing, data, digests of every rank)."""
    cfg, train_set, val_set = plan.cfg, data.train_set, data.val_set
    digest = weight_digest(parts.model)
    digests = _gather(digest, dist_info)
    run_steps = plan.total_steps - plan.start_step
    samples = run_steps * loop.batch_size * dist_info.world
    losses, val_history = history.history, history.val_history
    window = min(FINAL_WINDOW, len(losses['loss']))
    first = min(10, len(losses['loss']))
    step_time = loop.step_time
    return {
        'rank': dist_info.rank, 'task': task, 'steps': plan.total_steps, 'start_step': plan.start_step,
        'world_size': dist_info.world, 'batch_size': loop.batch_size,
        'global_batch_size': loop.batch_size * dist_info.world,
        'image_streams': list(cfg.image_streams), 'image_size': [cfg.image_height, cfg.image_width],
        'action_mode': cfg.action_mode, 'train_episodes': train_set.names, 'val_episode': val_set.names[0],
        'train_samples': len(train_set), 'val_samples': len(val_set), **data.info,
        'dropped_pause_steps': {'train': train_set.dropped_pause_steps, 'val': val_set.dropped_pause_steps},
        'trimmed_hold_steps': {'train': train_set.trimmed_hold_steps, 'val': val_set.trimmed_hold_steps},
        'image_cache_mib': (train_set.image_bytes + val_set.image_bytes) / 2**20,
        'first': {k: float(np.mean(losses[k][:first])) for k in ('loss', 'l1', 'kl')},
        'final': {k: float(np.mean(losses[k][-window:])) for k in ('loss', 'l1', 'kl')},
        'final_window_steps': window,
        'val_l1': float(val_history['l1'][-1]) if val_history['l1'] else math.nan,
        'val_l1_per_joint': loop.last_val.get('l1_per_joint'), 'val_l1_unit': loop.last_val.get('unit'),
        'best_val_l1': history.best_val, 'best_step': history.best_step,
        'wall_time_s': time.perf_counter() - wall_start, 'load_time_s': data.load_time, 'train_time_s': step_time,
        'samples_per_s': samples / step_time if step_time > 0 else math.nan,
        'steps_per_s': run_steps / step_time if step_time > 0 else math.nan,
        'threads': torch.get_num_threads(), 'device': str(device), 'revision': revision,
        'weight_sha256': digest, 'initial_weight_sha256': parts.initial_digests, 'rank_weight_sha256': digests,
        'ranks_in_sync': len(set(digests)) == 1 and len(set(parts.initial_digests)) == 1,
        'resumed_from': str(plan.resume) if plan.resume is not None else None,
        'seed': cfg.seed, 'val_every': plan.val_every, 'checkpoint_every': plan.checkpoint_every,
    }


# ----------------------------------------------------------------------------------------------------------
# validation, plots, seeds, digests


def evaluate(model: ACT, dataset: EpisodeDataset, device: torch.device | str,
             batch_size: int = VAL_BATCH) -> dict[str, Any]:
    """Validation of ``model`` on ``dataset`` in eval mode with z = 0 (inference): masked L1 of the chunks.

    Returns 'l1' (normalised, the mean over all valid elements: the same quantity as the training L1),
    'l1_per_joint' (per action dimension, in the unit the model learns: ``action_unit``) and 'unit'.
    """
    was_training = model.training
    model.eval()
    sums = torch.zeros(dataset.config.action_dim, dtype=torch.float64)
    valid = 0
    try:
        with torch.no_grad():
            for start in range(0, len(dataset), batch_size):
                batch = dataset.batch(range(start, min(start + batch_size, len(dataset))))
                pred = model(batch['state'].to(device), images_to_tensor(batch['images'].to(device))).actions.cpu()
                keep = (~batch['action_is_pad'])[..., None].to(pred.dtype)  # (B, K, 1)
                sums += ((pred - batch['actions']).abs() * keep).sum(dim=(0, 1)).double()
                valid += int(keep.sum())
    finally:
        model.train(was_training)
    per_dim = (sums / max(valid, 1)).numpy()  # normalised, (A,)
    return {'l1': float(per_dim.mean()),
            'l1_per_joint': (per_dim * dataset.normalizer.action_std).tolist(),
            'unit': action_unit(dataset)}


def action_unit(dataset: EpisodeDataset) -> str:
    """The unit of the actions the model learns: 'rad' (joint targets), 'effective lever' (valve commands past the
    dead zone, a fraction of full deflection: ``valve_dead_zone``) or 'counts' (raw valve commands)."""
    if dataset.config.action_mode != 'valve':
        return 'rad'
    return 'effective lever' if dataset.normalizer.action_dead_zone is not None else 'counts'


def plot_loss_curve(path: str | Path, history: dict[str, list], val_history: dict[str, list], title: str = '',
                    kl_weight: float | None = None, action_loss: str = 'l1') -> Path:
    """PNG of the training loss (``action_loss`` + kl_weight KL), the L1, the KL and the validation L1 against the
    step (matplotlib, no pyplot state)."""
    steps = np.asarray(history['step'])
    fig = Figure(figsize=(13, 3.6))
    axes = fig.subplots(1, 3)
    titles = loss_curve_titles(kl_weight, action_loss)
    for ax, key, label in zip(axes, ('loss', 'l1', 'kl'), titles):
        values = np.asarray(history[key], dtype=float)
        ax.plot(steps, values, lw=0.6, alpha=0.4, color='C0', label='train (per step)')
        if len(values) >= 20:
            width = max(5, len(values) // 50)
            smooth = np.convolve(values, np.ones(width) / width, mode='valid')
            ax.plot(steps[width - 1:], smooth, lw=1.4, color='C0', label=f'train ({width}-step mean)')
        if key == 'l1' and val_history['step']:
            ax.plot(val_history['step'], val_history['l1'], 'o-', ms=3, color='C3', label='validation (z = 0)')
        if len(values) and np.all(values > 0):
            ax.set_yscale('log')
        ax.set_title(label, fontsize=10)
        ax.set_xlabel('step')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    return path


def loss_curve_titles(kl_weight: float | None = None, action_loss: str = 'l1') -> tuple[str, str, str]:
    """Titles of the three panels of ``loss_curve.png``: the trained loss, the logged L1, the KL."""
    beta = 'beta' if kl_weight is None else f'{kl_weight:g}'
    recon = action_loss.upper()
    return (f'loss = {recon} + {beta} KL',
            'L1 of the normalised actions' + (' (logged; trained on L2)' if recon == 'L2' else ''), 'KL')


def step_seed(seed: int, step: int, rank: int = 0) -> int:
    """Seed of the torch generator at optimisation ``step`` on ``rank`` (a hash of the three; 63 bits)."""
    hi, lo = np.random.SeedSequence([seed % 2**32, seed // 2**32, step, rank]).generate_state(2)
    return (int(hi) << 32 | int(lo)) & (2**63 - 1)


def weight_digest(model: torch.nn.Module) -> str:
    """SHA-256 of all parameters and buffers (state-dict order, CPU bytes): equal digests = identical weights."""
    sha = hashlib.sha256()
    for name, tensor in model.state_dict().items():
        sha.update(name.encode())
        sha.update(tensor.detach().to('cpu').contiguous().view(-1).view(torch.uint8).numpy().tobytes())
    return sha.hexdigest()


# ----------------------------------------------------------------------------------------------------------
# helpers


class _LossModule(torch.nn.Module):
    """``ACT.loss`` as a module's ``forward``, so that DDP's gradient synchronisation sees the call."""

    def __init__(self, act: ACT) -> None:
        super().__init__()
        self.model = act

    def forward(self, state: torch.Tensor, images: torch.Tensor, actions: torch.Tensor,
                action_is_pad: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.model.loss(state, images, actions, action_is_pad)


def _resume_config(ckpt: Checkpoint, config: PolicyConfig | str | Path | None, task: str, resume: str | Path, *,
                   seed: int | None, streams: Sequence[str] | None, action_mode: str | None) -> PolicyConfig:
    """The config of a resumed run: the checkpoint's (only ``RESUME_MUTABLE`` may differ from what is given)."""
    if ckpt.optimizer_state is None:
        raise CheckpointError(f'{resume}: checkpoint has no optimizer state (best.pt?); resume from checkpoint.pt')
    have_task = ckpt.extra.get('task')
    if have_task != task:
        raise CheckpointError(f'{resume}: checkpoint was trained for task {have_task!r}, not {task!r}')
    cfg = ckpt.config
    if config is not None:
        given = config if isinstance(config, PolicyConfig) else load_policy_config(config)
        given, _ = resolve_task_config(given, task, streams, action_mode)
        given = given.replace(seed=seed) if seed is not None else given
        _check_resume_config(cfg, given, resume)
        cfg = cfg.replace(device=given.device)
    elif seed is not None and seed != cfg.seed:
        raise CheckpointError(f'{resume}: checkpoint was trained with seed {cfg.seed}, not {seed}')
    if streams is not None or action_mode is not None:
        check, _ = resolve_task_config(cfg, task, streams, action_mode)
        _check_resume_config(cfg, check, resume)
    return cfg


def _check_resume_config(have: PolicyConfig, given: PolicyConfig, where: str | Path) -> None:
    diffs = []
    for f in dataclasses.fields(have):
        if f.name in RESUME_MUTABLE:
            continue
        a, b = getattr(have, f.name), getattr(given, f.name)
        if a != b:
            diffs.append(f'{f.name}: checkpoint {a!r}, given {b!r}')
    if diffs:
        raise CheckpointError(f'{where}: the configuration differs from the checkpoint\'s (only '
                              f'{list(RESUME_MUTABLE)} may change on resume): ' + '; '.join(diffs))


def _init_distributed(cfg: PolicyConfig) -> _Dist:
    """Join the process group when launched by torchrun (WORLD_SIZE > 1): nccl on CUDA, gloo on CPU."""
    world = int(os.environ.get('WORLD_SIZE', '1'))
    if world <= 1:
        return _Dist()
    rank = int(os.environ['RANK'])
    local_rank = int(os.environ.get('LOCAL_RANK', '0'))
    cuda = cfg.device.startswith('cuda')
    if cuda:
        torch.cuda.set_device(local_rank)
    created = False
    if not dist.is_initialized():
        dist.init_process_group(backend='nccl' if cuda else 'gloo')  # env://: MASTER_ADDR, MASTER_PORT from torchrun
        created = True
    return _Dist(rank=rank, world=world, local_rank=local_rank, created=created)


def _gather(value: str, info: _Dist) -> list[str]:
    if info.world <= 1:
        return [value]
    out: list[Any] = [None] * info.world
    dist.all_gather_object(out, value)
    return [str(v) for v in out]


def _available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


__all__ = ['FINAL_WINDOW', 'RESUME_MUTABLE', 'VAL_BATCH', 'History', 'LoopResult', 'ModelParts', 'RunFiles',
           'RunPlan', 'TrainData', 'TrainResult', 'action_unit', 'apply_overrides', 'build_model', 'evaluate',
           'load_data', 'loss_curve_titles', 'plan_run', 'plot_loss_curve', 'setup_process', 'step_seed', 'train',
           'train_loop', 'train_metrics', 'train_step', 'weight_digest']
