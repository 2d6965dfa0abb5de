"""Train an ACT policy on demonstration bags (one bag per episode), in one process or data-parallel (DDP).

    exact train --task reach --data bags/reach --config params/policy/cpu.yaml --out runs/reach
    exact train --task reach --data bags/reach --out runs/reach --resume runs/reach/checkpoint.pt --steps 6000
    exact train --task reach --data bags/reach --config params/policy/cpu.yaml --out runs/lr3 --set lr=3e-4
    torchrun --nproc_per_node=2 -m exact.policy.training --task dig_dump --data bags/dig_dump \\
        --config params/policy/paper.yaml --out runs/dig_dump            # data-parallel (DDP), one GPU per process

The command line only (argparse and the ``--members`` loop); the work is ``exact.policy.training.train``, imported
when the command runs, so that ``exact --help`` does not import torch. See that module for what a run writes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml

from exact.constants import TASKS


def parse_set(item: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--set`` -> (key, the value read as YAML, ``3e-4`` a float, ``[camera]`` a list)."""
    key, sep, text = item.partition('=')
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f'{item!r}: write KEY=VALUE, e.g. lr=3e-4')
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise argparse.ArgumentTypeError(f'{item!r}: the value is not YAML: {exc}') from exc
    if isinstance(value, str):  # YAML 1.1 reads 3e-4 (no dot) as a string
        try:
            value = float(value)
        except ValueError:
            pass
    return key.strip(), value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``exact train``."""
    parser.usage = ('exact train --task TASK --data DIR [DIR ...] --out RUN (--config FILE | --resume CKPT) '
                    '[options]')
    parser.add_argument('--task', required=True, choices=TASKS, help='task of the episodes')
    parser.add_argument('--data', required=True, nargs='+', metavar='DIR', help='bags or directories of bags')
    parser.add_argument('--config', metavar='FILE', help='policy YAML (params/policy/*.yaml); required unless '
                        '--resume (then the checkpoint\'s is used, and a given one must agree with it)')
    parser.add_argument('--set', dest='overrides', action='append', type=parse_set, default=[],
                        metavar='KEY=VALUE', help='set a field of the config (repeatable; the value is YAML: '
                        '--set lr=3e-4 --set image_streams=[camera]); written to RUN/config.yaml')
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
    parser.add_argument('--keep-checkpoints', type=int, default=3, metavar='N', help='keep the last N of those in '
                        'RUN/checkpoints/step_*.pt besides best.pt and checkpoint.pt (default 3; 0: none)')
    parser.add_argument('--no-tensorboard', action='store_true', help='no TensorBoard event files (RUN/tensorboard; '
                        'RUN/train_log.csv is always written)')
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
    # the implementation (torch) only now that the command runs
    from exact.config import ConfigError
    from exact.data.bagio import BagError
    from exact.policy.checkpoint import MEMBER_PREFIX, CheckpointError
    from exact.policy.training.train import apply_overrides, train

    overrides = dict(args.overrides)
    try:
        given = apply_overrides(args.config, overrides) if args.config is not None else None
        members = args.members if args.members is not None else (
            given.members if given is not None and args.resume is None else 1)
        if members < 1:
            print(f'exact train: --members must be >= 1, got {members}', file=sys.stderr)
            return 2
        if members > 1 and args.resume is not None:
            print('exact train: --members with --resume: resume each RUN/member_i on its own (--members 1)',
                  file=sys.stderr)
            return 2
        if args.resume is None:
            overrides['members'] = members  # RUN/config.yaml records the trainings that were run
        seed0 = args.seed if args.seed is not None else (given.seed if given is not None else None)
        for i in range(members):
            out = Path(args.out) / f'{MEMBER_PREFIX}{i}' if members > 1 else args.out
            seed = args.seed if members == 1 else seed0 + i
            result = train(args.config, args.task, args.data, out, resume=args.resume, steps=args.steps,
                           val_episode=args.val_episode, seed=seed, streams=args.streams,
                           action_mode=args.action_mode, val_every=args.val_every,
                           checkpoint_every=args.checkpoint_every, threads=args.threads, tolerance=args.tolerance,
                           min_steps=args.min_steps, deterministic=args.deterministic, progress=not args.no_progress,
                           overrides=overrides, keep_checkpoints=args.keep_checkpoints,
                           tensorboard=not args.no_tensorboard)
            if result.metrics.get('rank') == 0:
                print(summary_line(result.metrics, result.out_dir, i, members, seed))
    except (BagError, CheckpointError, ConfigError, ValueError, OSError) as exc:
        print(f'exact train: {exc}', file=sys.stderr)
        return 1
    return 0


def summary_line(m: dict, out_dir: Path, member: int = 0, members: int = 1, seed: int | None = None) -> str:
    """What ``exact train`` prints when a run (or member ``member`` of ``members``) is done."""
    who = f'member {member + 1}/{members} (seed {seed}): ' if members > 1 else ''
    return (f'{who}{m["task"]}: {m["steps"]} steps, train L1 {m["final"]["l1"]:.4f}, validation L1 '
            f'{m["val_l1"]:.4f} (best {m["best_val_l1"]:.4f} at step {m["best_step"]}), '
            f'{m["samples_per_s"]:.1f} samples/s, {m["wall_time_s"] / 60:.1f} min; wrote {out_dir}')


def main(argv: list[str] | None = None) -> int:
    """``python -m exact.policy.training`` (what ``torchrun -m`` runs): the options of ``exact train``."""
    parser = argparse.ArgumentParser(prog='exact train', description=__doc__.strip().splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
