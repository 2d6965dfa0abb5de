"""Evaluate a trained policy: ``exact eval --checkpoint RUN --data DIR [--baselines] [--json]``.

    exact eval --checkpoint runs/reach --data bags/reach                       # offline + 50 closed-loop episodes
    exact eval --checkpoint runs/dig_dump --data bags/dig_dump --baselines --baseline-chunk1 runs/dd_c1/checkpoint.pt
    exact eval --checkpoint runs/reach/best.pt --data bags/reach --episodes 0 --json   # offline protocol only
    exact eval --checkpoint runs/reach_a runs/reach_b runs/reach_c --data bags/reach   # three trainings averaged

The command line only; the work is ``exact.policy.eval.evaluate`` (the protocols, rows and outputs are described
there), imported when the command runs, so that ``exact --help`` does not import torch.
"""

from __future__ import annotations

import argparse
import json
import sys

from exact.constants import TASKS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``exact eval``."""
    parser.add_argument('--checkpoint', required=True, nargs='+', metavar='RUN', help='run directory (its '
                        'checkpoint.pt) or a checkpoint file; several: their chunks averaged as one policy '
                        '(PolicyAverage), the first one\'s held-out episode and statistics used')
    parser.add_argument('--data', required=True, nargs='+', metavar='DIR', help='the bags the policy was trained '
                        'on (the held-out one is evaluated offline)')
    parser.add_argument('--out', metavar='DIR', help='output directory (default: RUN/eval)')
    parser.add_argument('--json', action='store_true', help='print the metrics as JSON on stdout')
    parser.add_argument('--task', choices=TASKS, help='task (default: the checkpoint\'s)')
    parser.add_argument('--episode', metavar='NAME', help='bag for the offline protocol (default: the held-out one)')
    parser.add_argument('--valve-model', metavar='FILE', help='valve model YAML integrating the offline joints '
                        '(default: params/plants/paper_linear.yaml, Eq. 1)')
    parser.add_argument('--episodes', type=int, default=50, help='closed-loop start states per row (0: offline '
                        'only; default 50)')
    parser.add_argument('--seed-base', type=int, default=1_000_000, help='closed-loop episode i starts from seed '
                        'SEED_BASE + i (default 1000000)')
    parser.add_argument('--baselines', action='store_true', help='add ACT with ensembling off, the change '
                        '(execution horizon chunk_size / 3) and --baseline-chunk1')
    parser.add_argument('--baseline-chunk1', metavar='CKPT', help='chunk-1 checkpoint (single-step behaviour '
                        'cloning) on the same data')
    parser.add_argument('--execution', nargs='+', default=[], metavar='SPEC', help='extra rows: executions of the '
                        'checkpoint, e.g. horizon:h=5 ensemble:m=0.1 off (see exact.policy.execution)')
    parser.add_argument('--act-execution', metavar='SPEC', help="the 'act' row runs this execution instead of the "
                        "checkpoint's own (as act_policy -p execution:=SPEC), e.g. ensemble:m=0.01")
    parser.add_argument('--plant', default='realistic', help='closed-loop valve model: plant name or YAML '
                        '(default realistic)')
    parser.add_argument('--render-resolution', type=_resolution, metavar='HxW', help='closed-loop render size '
                        '(default: the recorded bags\')')
    parser.add_argument('--lidar-beams', type=_resolution, metavar='CHANNELSxCOLUMNS', help='closed-loop LiDAR '
                        'beams (default: the sensors file, as exact generate)')
    parser.add_argument('--jpeg-quality', type=int, default=90, help='camera JPEG quality as in the bags (0: raw)')
    parser.add_argument('--max-steps', type=int, help='closed-loop step limit (default: the task\'s MAX_STEPS)')
    parser.add_argument('--still-s', type=float, default=2.0, help='end an episode once the machine stood still '
                        'this long after moving [s] (default 2)')
    parser.add_argument('--no-operator-reference', action='store_true', help='do not run the scripted operator '
                        'from the same start states')
    parser.add_argument('--machine-model', metavar='FILE', help='fitted valve model (YAML) of the machine: valve '
                        'commands decoded for it (same speeds as on the training plant; exact.policy.decoding); '
                        "default: the training plant's dead zones")
    parser.add_argument('--no-hold-drift', action='store_true', help="with --machine-model: leave the model's drift "
                        'at neutral (a cylinder leak) to the policy instead of holding it with the valve')
    parser.add_argument('--device', help='torch device (default: cpu)')
    parser.add_argument('--backend', choices=('torch', 'onnxruntime'), default='torch', help='inference runtime '
                        '(default torch, the reference; onnxruntime exports each policy in memory first)')
    parser.add_argument('--input-size', type=_resolution, metavar='HxW', help='frames the policy\'s graph takes, '
                        "area-resized to the model's size inside it (e.g. 480x640 with --render-resolution 480x640 "
                        'for a 96x128 policy); default the model\'s size')
    parser.add_argument('--autocast', choices=('auto', 'none', 'bfloat16'), help='torch numeric mode (default: the '
                        "checkpoint's inference_autocast; auto: bf16 only where the CPU/GPU has it natively and it "
                        'times faster)')
    parser.add_argument('--threads', type=int, help='torch CPU threads (default: torch\'s; use 1 when other processes '
                        'share the cores: oversubscribed threads slow small models down up to 100x)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bars')


def run(args: argparse.Namespace) -> int:
    """Entry point of ``exact eval``."""
    # the implementation (torch) only now that the command runs
    from exact.config import ConfigError
    from exact.data.bagio import BagError
    from exact.policy.checkpoint import CheckpointError
    from exact.policy.eval.evaluate import evaluate, format_table

    try:
        metrics = evaluate(args.checkpoint, args.data, out_dir=args.out, task=args.task, episode=args.episode,
                           valve_model=args.valve_model, episodes=args.episodes, seed_base=args.seed_base,
                           baselines=args.baselines, baseline_chunk1=args.baseline_chunk1,
                           executions=args.execution, plant=args.plant, render_resolution=args.render_resolution,
                           lidar_beams=args.lidar_beams, jpeg_quality=args.jpeg_quality, max_steps=args.max_steps,
                           still_s=args.still_s, operator_reference=not args.no_operator_reference,
                           device=args.device or 'cpu', threads=args.threads, backend=args.backend,
                           autocast=args.autocast, input_size=args.input_size, machine_model=args.machine_model,
                           hold_drift=not args.no_hold_drift, act_execution=args.act_execution,
                           progress=not args.no_progress)
    except (BagError, CheckpointError, ConfigError, FileNotFoundError, ValueError) as exc:
        print(f'exact eval: {exc}', file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        print(format_table(metrics))
        print(f'wrote {metrics["files"]["report"]} and {metrics["files"]["metrics"]}')
    return 0


def _resolution(text: str) -> tuple[int, int]:
    """'HxW' -> (H, W): the generator's parser (one place for it), imported when an option needs it."""
    from exact.sim.generate import parse_resolution

    return parse_resolution(text)


__all__ = ['add_arguments', 'run']
