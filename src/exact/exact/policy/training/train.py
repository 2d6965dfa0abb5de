"""Train an ACT policy on demonstration bags (one bag per episode), in one process or data-parallel (DDP).

    exact train --task reach --data bags/reach --config params/policy/cpu.yaml --out runs/reach
    exact train --task reach --data bags/reach --out runs/reach --resume runs/reach/checkpoint.pt --steps 6000
    torchrun --nproc_per_node=2 -m exact.policy.train --task dig_dump --data bags/dig_dump \\
        --config params/policy/paper.yaml --out runs/dig_dump            # data-parallel (DDP), one GPU per process

One bag per episode (:mod:`exact.data.schema`); the last bag in sorted order (or ``--val-episode``) is held
out and its validation L1 (normalised, z = 0, eval mode) is measured every ``--val-every`` steps. The task sets
the image streams and the action mode (``exact.policy.dataset.resolve_task_config``).

RUN/ receives ``checkpoint.pt`` (latest: weights, optimizer state, step, loss history; resumable), ``best.pt``
(lowest validation L1), ``loss_curve.png``, ``metrics.json`` and ``config.yaml`` (the configuration used).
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

import argparse
import dataclasses
import hashlib
import json
import math
import os
import random
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import torch

    from exact.policy.act import ACT
    from exact.policy.config import PolicyConfig
    from exact.policy.dataset import EpisodeDataset
    from exact.policy.normalize import Normalizer

#: Tasks (as ``exact.policy.dataset.TASKS``; repeated here so that ``exact --help`` does not import torch).
TASK_CHOICES: tuple[str, ...] = ('reach', 'dig_dump', 'dig_dump_return')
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
class _Dist:
    rank: int = 0
    world: int = 1
    local_rank: int = 0
    created: bool = False

    @property
    def main(self) -> bool:
        return self.rank == 0


# ----------------------------------------------------------------------------------------------------------
# command line


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``exact train``."""
    parser.add_argument('--task', required=True, choices=TASK_CHOICES, help='task of the episodes')
    parser.add_argument('--data', required=True, nargs='+', metavar='DIR', help='bags or directories of bags')
    parser.add_argument('--config', metavar='FILE', help='policy YAML (params/policy/*.yaml); with --resume '
                        'optional (the checkpoint\'s is used and must agree)')
    parser.add_argument('--out', required=True, metavar='RUN', help='run directory for checkpoints, plots, metrics')
    parser.add_argument('--steps', type=int, help='total optimisation steps (default: training_steps of the config)')
    parser.add_argument('--resume', metavar='CKPT', help='continue from this checkpoint (e.g. RUN/checkpoint.pt)')
    parser.add_argument('--val-episode', metavar='NAME', help='held-out bag (default: the last in sorted order)')
    parser.add_argument('--seed', type=int, help='seed of every generator (default: the config\'s)')
    parser.add_argument('--members', type=int, metavar='N', help='train N policies, seeds SEED .. SEED + N - 1, '
                        'into RUN/member_0 .. member_N-1; exact eval and act_policy run such a run as their average '
                        '(PolicyAverage; default: the config\'s members, 1 = one policy in RUN)')
    parser.add_argument('--streams', nargs='+', metavar='STREAM', help='override the task\'s image streams')
    parser.add_argument('--action-mode', choices=('valve', 'joint'), help='override the task\'s action mode')
    parser.add_argument('--val-every', type=int, metavar='N', help='validate every N steps (default: steps/20, '
                        '<= 1000)')
    parser.add_argument('--checkpoint-every', type=int, metavar='N', help='write checkpoint.pt every N steps '
                        '(default: as --val-every)')
    parser.add_argument('--threads', type=int, help='torch CPU threads per process (default: cores / local '
                        'processes)')
    parser.add_argument('--tolerance', type=float, default=0.05, help='alignment tolerance of actions and frames '
                        'to the joint states [s] (default 0.05)')
    parser.add_argument('--min-steps', type=int, help='fewest steps per episode (default: chunk_size)')
    parser.add_argument('--deterministic', action='store_true', help='torch deterministic algorithms (CUDA)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bars')


def run(args: argparse.Namespace) -> int:
    """Entry point of ``exact train``."""
    if args.config is None and args.resume is None:
        print('exact train: --config is required (unless --resume gives a checkpoint)', file=sys.stderr)
        return 2
    from exact.config import ConfigError
    from exact.data.bagio import BagError
    from exact.policy.checkpoint import MEMBER_PREFIX, CheckpointError
    from exact.policy.config import load_policy_config

    try:
        given = load_policy_config(args.config) if args.config is not None else None
        members = args.members if args.members is not None else (
            given.members if given is not None and args.resume is None else 1)
        if members < 1:
            print(f'exact train: --members must be >= 1, got {members}', file=sys.stderr)
            return 2
        if members > 1 and args.resume is not None:
            print('exact train: --members with --resume: resume each RUN/member_i on its own (--members 1)',
                  file=sys.stderr)
            return 2
        seed0 = args.seed if args.seed is not None else (given.seed if given is not None else None)
        for i in range(members):
            out = Path(args.out) / f'{MEMBER_PREFIX}{i}' if members > 1 else args.out
            seed = args.seed if members == 1 else seed0 + i
            result = train(args.config, args.task, args.data, out, resume=args.resume, steps=args.steps,
                           val_episode=args.val_episode, seed=seed, streams=args.streams,
                           action_mode=args.action_mode, val_every=args.val_every,
                           checkpoint_every=args.checkpoint_every, threads=args.threads, tolerance=args.tolerance,
                           min_steps=args.min_steps, deterministic=args.deterministic, progress=not args.no_progress)
            if result.metrics.get('rank') == 0:
                m = result.metrics
                who = f'member {i + 1}/{members} (seed {seed}): ' if members > 1 else ''
                print(f'{who}{m["task"]}: {m["steps"]} steps, train L1 {m["final"]["l1"]:.4f}, validation L1 '
                      f'{m["val_l1"]:.4f} (best {m["best_val_l1"]:.4f} at step {m["best_step"]}), '
                      f'{m["samples_per_s"]:.1f} samples/s, {m["wall_time_s"] / 60:.1f} min; wrote '
                      f'{result.out_dir}')
    except (BagError, CheckpointError, ConfigError, ValueError) as exc:
        print(f'exact train: {exc}', file=sys.stderr)
        return 1
    return 0


# ----------------------------------------------------------------------------------------------------------
# training


def train(config: PolicyConfig | str | Path | None, task: str, data: str | Path | Sequence[str | Path],
          out_dir: str | Path, resume: str | Path | None = None, *, steps: int | None = None,
          val_episode: str | None = None, seed: int | None = None, streams: Sequence[str] | None = None,
          action_mode: str | None = None, val_every: int | None = None, checkpoint_every: int | None = None,
          threads: int | None = None, tolerance: float = 0.05, min_steps: int | None = None,
          deterministic: bool = False, progress: bool = True) -> TrainResult:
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
    """
    import numpy as np
    import torch

    from exact.policy import dataset as ds_mod
    from exact.policy.checkpoint import CheckpointError, load_checkpoint, source_revision
    from exact.policy.config import PolicyConfig, load_policy_config, save_policy_config

    wall_start = time.perf_counter()
    ds_mod.check_task(task)
    out_dir = Path(out_dir)
    ckpt = None
    notes: list[str] = []
    if resume is not None:
        ckpt = load_checkpoint(resume, device='cpu')
        if ckpt.optimizer_state is None:
            raise CheckpointError(f'{resume}: checkpoint has no optimizer state (best.pt?); resume from '
                                  'checkpoint.pt')
        have_task = ckpt.extra.get('task')
        if have_task != task:
            raise CheckpointError(f'{resume}: checkpoint was trained for task {have_task!r}, not {task!r}')
        cfg = ckpt.config
        if config is not None:
            given = config if isinstance(config, PolicyConfig) else load_policy_config(config)
            given, _ = ds_mod.resolve_task_config(given, task, streams, action_mode)
            given = given.replace(seed=seed) if seed is not None else given
            _check_resume_config(cfg, given, resume)
            cfg = cfg.replace(device=given.device)
        elif seed is not None and seed != cfg.seed:
            raise CheckpointError(f'{resume}: checkpoint was trained with seed {cfg.seed}, not {seed}')
        if streams is not None or action_mode is not None:
            check, _ = ds_mod.resolve_task_config(cfg, task, streams, action_mode)
            _check_resume_config(cfg, check, resume)
        notes.append(f'resuming {resume} at step {ckpt.step}')
    else:
        if config is None:
            raise ValueError('train: config is required unless resuming')
        source = config if isinstance(config, PolicyConfig) else load_policy_config(config)
        cfg, notes = ds_mod.resolve_task_config(source, task, streams, action_mode)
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

    # --- processes, device, threads, seeds ------------------------------------------------------------
    dist_info = _init_distributed(cfg)
    if dist_info.world > 1 and cfg.device.startswith('cuda:'):
        notes.append(f'device {cfg.device} -> cuda (one GPU per process: cuda:{dist_info.local_rank})')
        cfg = cfg.replace(device='cuda')
    progress = progress and dist_info.main
    try:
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
        device = torch.device(cfg.device)
        if dist_info.main:
            for note in notes:
                print(f'exact train: {note}', file=sys.stderr)

        # --- data --------------------------------------------------------------------------------------
        load_start = time.perf_counter()
        if ckpt is not None and val_episode is None:
            val_episode = ckpt.extra.get('val_episode')
        train_paths, val_path = ds_mod.split_episodes(data, val_episode)
        if ckpt is not None:
            want = list(ckpt.extra.get('train_episodes', []))
            have = [p.name for p in train_paths]
            if want != have:
                raise CheckpointError(f'{resume}: checkpoint was trained on episodes {want} (held out '
                                      f'{ckpt.extra.get("val_episode")!r}); the data gives {have} (held out '
                                      f'{val_path.name!r})')
        episodes = ds_mod.load_all(train_paths + [val_path], cfg, tolerance, min_steps, task, progress)
        data_info = ds_mod.data_summary(episodes)  # action topic of every episode, duplicates dropped
        if dist_info.main:
            for line in ds_mod.data_log_lines(episodes):
                print(f'exact train: {line}', file=sys.stderr)
        train_set = ds_mod.EpisodeDataset(episodes[:-1], cfg,
                                          normalizer=ckpt.normalizer if ckpt is not None else None)
        val_set = ds_mod.EpisodeDataset(episodes[-1:], cfg, normalizer=train_set.normalizer)
        if cfg.drop_pauses and dist_info.rank == 0:
            total = len(train_set) + train_set.dropped_pause_steps + train_set.trimmed_hold_steps
            print(f'exact train: drop_pauses: trained without {train_set.dropped_pause_steps} of {total} steps '
                  f'(operator pauses); validation without {val_set.dropped_pause_steps}', file=sys.stderr)
        if cfg.final_hold_keep is not None and dist_info.rank == 0:
            print(f'exact train: final_hold_keep {cfg.final_hold_keep}: trained without {train_set.trimmed_hold_steps} '
                  f'steps of final holds; validation without {val_set.trimmed_hold_steps}', file=sys.stderr)
        del episodes
        load_time = time.perf_counter() - load_start

        # --- model, optimiser ---------------------------------------------------------------------------
        from exact.policy import augment
        from exact.policy.act import build_act, build_optimizer

        torch.manual_seed(cfg.seed)
        model = build_act(cfg)
        if ckpt is not None:
            model.load_state_dict(ckpt.model.state_dict())
        initial_digest = weight_digest(model)
        optimizer = build_optimizer(model, cfg)
        if ckpt is not None:
            optimizer.load_state_dict(ckpt.optimizer_state)
        net: torch.nn.Module = _loss_module(model)
        if dist_info.world > 1:
            import warnings

            from torch.nn.parallel import DistributedDataParallel

            # 1x1-conv weights (C, D, 1, 1) get gradients whose size-1 dims have other strides: same memory
            # layout, a spurious performance warning of the reducer
            warnings.filterwarnings('ignore', message='Grad strides do not match bucket view strides')
            net = DistributedDataParallel(net, device_ids=[dist_info.local_rank] if device.type == 'cuda' else None)
        initial_digests = _gather(initial_digest, dist_info)

        # --- state carried across resumes ---------------------------------------------------------------
        extra = ckpt.extra if ckpt is not None else {}
        history = {k: list(v) for k, v in extra.get('history', {}).items()} or \
            {'step': [], 'loss': [], 'l1': [], 'kl': []}
        val_history = {k: list(v) for k, v in extra.get('val_history', {}).items()} or {'step': [], 'l1': []}
        best_val = float(extra.get('best_val_l1', math.inf))
        best_step = int(extra.get('best_step', -1))
        del ckpt

        info = {'task': task, 'train_episodes': train_set.names, 'val_episode': val_set.names[0],
                'seed': cfg.seed, 'world_size': dist_info.world}
        ckpt_path, best_path = out_dir / 'checkpoint.pt', out_dir / 'best.pt'
        revision = source_revision() if dist_info.main else 'unknown'
        if dist_info.main:
            out_dir.mkdir(parents=True, exist_ok=True)
            save_policy_config(out_dir / 'config.yaml', cfg)

        def checkpoint_extra() -> dict[str, Any]:
            return {**info, 'history': history, 'val_history': val_history, 'best_val_l1': best_val,
                    'best_step': best_step}

        # --- loop --------------------------------------------------------------------------------------
        from torch.utils.data.distributed import DistributedSampler
        from tqdm import tqdm

        sampler = DistributedSampler(train_set, num_replicas=dist_info.world, rank=dist_info.rank, shuffle=True,
                                     seed=cfg.seed, drop_last=False)
        per_rank = sampler.num_samples
        batch_size = min(cfg.batch_size, per_rank)
        if batch_size < cfg.batch_size and dist_info.main:
            print(f'exact train: only {per_rank} training samples per process; batch {batch_size} instead of '
                  f'{cfg.batch_size}', file=sys.stderr)
        batches_per_epoch = per_rank // batch_size
        epoch, order = -1, []
        step_time = 0.0
        last_val: dict[str, Any] = {}
        saved_step = start_step
        model.train()
        bar = tqdm(total=total_steps, initial=start_step, unit='step', desc=f'train {task}', disable=not progress,
                   dynamic_ncols=True)
        try:
            for step in range(start_step, total_steps):
                t0 = time.perf_counter()
                e, j = divmod(step, batches_per_epoch)
                if e != epoch:
                    sampler.set_epoch(e)
                    epoch, order = e, list(sampler)
                batch = train_set.batch(order[j * batch_size:(j + 1) * batch_size])
                torch.manual_seed(step_seed(cfg.seed, step, dist_info.rank))
                state = batch['state'].to(device, non_blocking=True)
                images = _images(batch['images'].to(device, non_blocking=True))
                if cfg.augment_shift:
                    images = augment.random_shift(images, cfg.augment_shift)
                if cfg.augment_state_noise:
                    state = augment.state_noise(state, cfg.augment_state_noise)
                actions = batch['actions'].to(device, non_blocking=True)
                pad = batch['action_is_pad'].to(device, non_blocking=True)
                terms = net(state, images, actions, pad)
                optimizer.zero_grad(set_to_none=True)
                terms['loss'].backward()
                if cfg.grad_clip_norm > 0:
                    torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip_norm)
                optimizer.step()
                logged = torch.stack([terms['loss'].detach(), terms['l1'].detach(), terms['kl'].detach()]).float()
                if dist_info.world > 1:
                    import torch.distributed as dist

                    dist.all_reduce(logged)
                    logged /= dist_info.world
                loss, l1, kl = (float(v) for v in logged.cpu())
                step_time += time.perf_counter() - t0
                done = step + 1
                for key, value in (('step', done), ('loss', loss), ('l1', l1), ('kl', kl)):
                    history[key].append(value)
                if not all(math.isfinite(v) for v in (loss, l1, kl)):
                    raise FloatingPointError(f'step {done}: loss {loss}, L1 {l1}, KL {kl} (lower lr, set '
                                             'grad_clip_norm)')
                if dist_info.main:
                    if done % val_every == 0 or done == total_steps:
                        last_val = evaluate(model, val_set, device, max(VAL_BATCH, cfg.batch_size))
                        val_history['step'].append(done)
                        val_history['l1'].append(last_val['l1'])
                        if last_val['l1'] < best_val:
                            best_val, best_step = last_val['l1'], done
                            _save(best_path, model, train_set.normalizer, done, None, checkpoint_extra(), revision)
                    if done % checkpoint_every == 0 or done == total_steps:
                        _save(ckpt_path, model, train_set.normalizer, done, optimizer, checkpoint_extra(), revision)
                        saved_step = done
                        plot_loss_curve(out_dir / 'loss_curve.png', history, val_history, task, cfg.kl_weight)
                    post = {'loss': f'{loss:.4f}', 'L1': f'{l1:.4f}', 'KL': f'{kl:.4f}'}
                    if val_history['l1']:
                        post['val'] = f'{val_history["l1"][-1]:.4f}'
                    bar.set_postfix(post, refresh=False)
                bar.update(1)
        except KeyboardInterrupt:
            done = len(history['step']) and history['step'][-1]
            if dist_info.main and done > saved_step:  # keep what was trained: resumable from here
                _save(ckpt_path, model, train_set.normalizer, done, optimizer, checkpoint_extra(), revision)
                print(f'exact train: interrupted; step {done} saved in {ckpt_path} (continue with --resume)',
                      file=sys.stderr)
            raise
        finally:
            bar.close()

        # --- wrap up -----------------------------------------------------------------------------------
        digest = weight_digest(model)
        digests = _gather(digest, dist_info)
        run_steps = total_steps - start_step
        samples = run_steps * batch_size * dist_info.world
        window = min(FINAL_WINDOW, len(history['loss']))
        first = min(10, len(history['loss']))
        metrics: dict[str, Any] = {
            'rank': dist_info.rank, 'task': task, 'steps': total_steps, 'start_step': start_step,
            'world_size': dist_info.world, 'batch_size': batch_size, 'global_batch_size': batch_size * dist_info.world,
            'image_streams': list(cfg.image_streams), 'image_size': [cfg.image_height, cfg.image_width],
            'action_mode': cfg.action_mode, 'train_episodes': train_set.names, 'val_episode': val_set.names[0],
            'train_samples': len(train_set), 'val_samples': len(val_set), **data_info,
            'dropped_pause_steps': {'train': train_set.dropped_pause_steps, 'val': val_set.dropped_pause_steps},
            'trimmed_hold_steps': {'train': train_set.trimmed_hold_steps, 'val': val_set.trimmed_hold_steps},
            'image_cache_mib': (train_set.image_bytes + val_set.image_bytes) / 2**20,
            'first': {k: float(np.mean(history[k][:first])) for k in ('loss', 'l1', 'kl')},
            'final': {k: float(np.mean(history[k][-window:])) for k in ('loss', 'l1', 'kl')},
            'final_window_steps': window,
            'val_l1': float(val_history['l1'][-1]) if val_history['l1'] else math.nan,
            'val_l1_per_joint': last_val.get('l1_per_joint'), 'val_l1_unit': last_val.get('unit'),
            'best_val_l1': best_val, 'best_step': best_step,
            'wall_time_s': time.perf_counter() - wall_start, 'load_time_s': load_time, 'train_time_s': step_time,
            'samples_per_s': samples / step_time if step_time > 0 else math.nan,
            'steps_per_s': run_steps / step_time if step_time > 0 else math.nan,
            'threads': torch.get_num_threads(), 'device': str(device), 'revision': revision,
            'weight_sha256': digest, 'initial_weight_sha256': initial_digests, 'rank_weight_sha256': digests,
            'ranks_in_sync': len(set(digests)) == 1 and len(set(initial_digests)) == 1,
            'resumed_from': str(resume) if resume is not None else None,
            'seed': cfg.seed, 'val_every': val_every, 'checkpoint_every': checkpoint_every,
        }
        if dist_info.main:
            (out_dir / 'metrics.json').write_text(json.dumps(_json_safe(metrics), indent=2) + '\n')
        if not metrics['ranks_in_sync']:
            raise RuntimeError(f'data-parallel ranks diverged: weight digests {digests} (initial {initial_digests})')
        return TrainResult(out_dir, ckpt_path, best_path if best_path.exists() else None, metrics)
    finally:
        if dist_info.created:
            import torch.distributed as dist

            dist.destroy_process_group()


def evaluate(model: ACT, dataset: EpisodeDataset, device: torch.device | str,
             batch_size: int = VAL_BATCH) -> dict[str, Any]:
    """Validation of ``model`` on ``dataset`` in eval mode with z = 0 (inference): masked L1 of the chunks.

    Returns 'l1' (normalised, the mean over all valid elements: the same quantity as the training L1),
    'l1_per_joint' (per action dimension, in data units) and 'unit' ('counts' or 'rad').
    """
    import torch

    was_training = model.training
    model.eval()
    sums = torch.zeros(dataset.config.action_dim, dtype=torch.float64)
    valid = 0
    try:
        with torch.no_grad():
            for start in range(0, len(dataset), batch_size):
                batch = dataset.batch(range(start, min(start + batch_size, len(dataset))))
                pred = model(batch['state'].to(device), _images(batch['images'].to(device))).actions.cpu()
                keep = (~batch['action_is_pad'])[..., None].to(pred.dtype)  # (B, K, 1)
                sums += ((pred - batch['actions']).abs() * keep).sum(dim=(0, 1)).double()
                valid += int(keep.sum())
    finally:
        model.train(was_training)
    per_dim = (sums / max(valid, 1)).numpy()  # normalised, (A,)
    return {'l1': float(per_dim.mean()),
            'l1_per_joint': (per_dim * dataset.normalizer.action_std).tolist(),
            'unit': 'counts' if dataset.config.action_mode == 'valve' else 'rad'}


def plot_loss_curve(path: str | Path, history: dict[str, list], val_history: dict[str, list], title: str = '',
                    kl_weight: float | None = None) -> Path:
    """PNG of the training loss, L1, KL and the validation L1 against the step (matplotlib Agg)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    steps = np.asarray(history['step'])
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    beta = 'beta' if kl_weight is None else f'{kl_weight:g}'
    for ax, key, label in ((axes[0], 'loss', f'loss = L1 + {beta} KL'), (axes[1], 'l1', 'L1 (normalised)'),
                           (axes[2], 'kl', 'KL')):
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
    plt.close(fig)
    return path


def step_seed(seed: int, step: int, rank: int = 0) -> int:
    """Seed of the torch generator at optimisation ``step`` on ``rank`` (a hash of the three; 63 bits)."""
    import numpy as np

    hi, lo = np.random.SeedSequence([seed % 2**32, seed // 2**32, step, rank]).generate_state(2)
    return (int(hi) << 32 | int(lo)) & (2**63 - 1)


def weight_digest(model: torch.nn.Module) -> str:
    """SHA-256 of all parameters and buffers (state-dict order, CPU bytes): equal digests = identical weights."""
    import torch

    sha = hashlib.sha256()
    for name, tensor in model.state_dict().items():
        sha.update(name.encode())
        sha.update(tensor.detach().to('cpu').contiguous().view(-1).view(torch.uint8).numpy().tobytes())
    return sha.hexdigest()


# ----------------------------------------------------------------------------------------------------------
# helpers


def _loss_module(model: ACT) -> torch.nn.Module:
    """``ACT.loss`` as a module's ``forward``, so that DDP's gradient synchronisation sees the call."""
    import torch

    class LossModule(torch.nn.Module):
        def __init__(self, act: ACT) -> None:
            super().__init__()
            self.model = act

        def forward(self, state: torch.Tensor, images: torch.Tensor, actions: torch.Tensor,
                    action_is_pad: torch.Tensor) -> dict[str, torch.Tensor]:
            return self.model.loss(state, images, actions, action_is_pad)

    return LossModule(model)


def _images(pixels: torch.Tensor) -> torch.Tensor:
    from exact.policy.normalize import images_to_tensor

    return images_to_tensor(pixels)  # (B, N, 3, H, W) float


def _save(path: Path, model: ACT, normalizer: Normalizer, step: int, optimizer: torch.optim.Optimizer | None,
          extra: dict[str, Any], revision: str) -> None:
    from exact.policy.checkpoint import save_checkpoint

    save_checkpoint(path, model, normalizer, step=step, optimizer=optimizer, extra=extra, revision=revision)


def _check_resume_config(have: PolicyConfig, given: PolicyConfig, where: str | Path) -> None:
    from exact.policy.checkpoint import CheckpointError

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
    import torch
    import torch.distributed as dist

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
    import torch.distributed as dist

    out: list[Any] = [None] * info.world
    dist.all_gather_object(out, value)
    return [str(v) for v in out]


def _available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def main(argv: list[str] | None = None) -> int:
    """``python -m exact.policy.train`` (what ``torchrun -m`` runs): the options of ``exact train``."""
    parser = argparse.ArgumentParser(prog='exact train', description=__doc__.strip().splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
