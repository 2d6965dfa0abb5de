"""Benchmarks of a policy configuration on this machine: parameters, latency and training-step time.

    python -m exact.policy.benchmark params/policy/cpu.yaml [--streams camera dig dump] [--threads 2] [--train]
    tools/run.sh python tools/bench_policy.py [--quick] [--json FILE] [--study BAG...]   # the README's table

The one implementation of both command lines (random weights and inputs: latency does not depend on the values):

- :func:`forward_latency`: the model's forward alone at batch 1 (fp32 NCHW, fp32 channels-last, bf16 autocast +
  channels-last), median.
- :func:`step_latency`: ``PolicyRunner.step`` (image checks and resizing, the model forward, temporal ensembling;
  ACT's ensembling queries the model at every step) at batch 1, p50 / p99; ``members`` > 1 times their average
  (``exact train --members``).
- :func:`train_rate`: one forward + backward + AdamW step at the configuration's batch size on random data, median.
- :func:`execution_study`: the > 1 Hz spectral and tracking errors of ACT's ensembling, the execution horizons and
  open-loop chunks (``exact.policy.execution``) on chunks that hold the recorded valve commands of bags with
  +-LAG steps of timing jitter and a smooth per-chunk error (offset + drift) -- a model of a policy that predicts
  the fast content but not its exact timing.
"""

from __future__ import annotations

import argparse
import contextlib
import platform
import statistics
import subprocess
import time
from collections.abc import Callable

import numpy as np
import torch

from exact.data import bagio, schema
from exact.policy.config import PolicyConfig, load_policy_config
from exact.policy.eval import metrics as em
from exact.policy.execution import parse_execution
from exact.policy.inference import PolicyAverage, PolicyRunner
from exact.policy.model.act import build_act, build_optimizer, count_parameters
from exact.policy.normalize import Normalizer

#: Executions compared by :func:`execution_study`.
STUDY_EXECUTIONS = ('ensemble', 'horizon:h=2', 'horizon:h=5', 'horizon:h=10', 'off')


def cpu_name() -> str:
    """The CPU model with its AVX-512 / AMX support (``lscpu``), for the benchmark's header."""
    try:
        out = subprocess.run(['lscpu'], capture_output=True, text=True, timeout=5).stdout
    except (OSError, subprocess.SubprocessError):
        return platform.processor() or 'unknown'
    name = next((line.split(':', 1)[1].strip() for line in out.splitlines() if line.startswith('Model name')), '?')
    flags = next((line for line in out.splitlines() if line.startswith('Flags')), '')
    amx = 'AMX' if 'amx_bf16' in flags else 'no AMX'
    avx = 'AVX-512' if 'avx512f' in flags else 'no AVX-512'
    return f'{name} ({avx}, {amx})'


def median_time(fn: Callable[[], None], repeats: int, warmup: int = 5) -> float:
    """Median wall time of ``fn()`` over ``repeats`` calls after ``warmup`` untimed ones [s]."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def forward_latency(config: PolicyConfig, repeats: int) -> dict:
    """Model size and the median forward time at batch 1 [ms] per memory format / precision (random weights)."""
    torch.manual_seed(0)
    model = build_act(config.replace(channels_last=False))
    out = {'parameters': count_parameters(model), 'backbone_parameters': count_parameters(model.backbone),
           'encoder_tokens': config.tokens_per_stream * config.num_streams + 2, 'forward_ms': {}}
    state = torch.randn(1, config.state_input_dim)
    images = torch.randn(1, config.num_streams, 3, config.image_height, config.image_width)
    model.eval()
    for label, channels_last, bf16 in (('fp32', False, False), ('fp32 channels_last', True, False),
                                       ('bf16 autocast + channels_last', True, True)):
        model.set_channels_last(channels_last)
        ctx = torch.autocast('cpu', dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()

        def forward(ctx=ctx) -> None:
            with torch.no_grad(), ctx:
                model(state, images)

        out['forward_ms'][label] = 1000 * median_time(forward, repeats)
    return out


def step_latency(config: PolicyConfig, input_hw: tuple[int, int], autocast: str, channels_last: bool,
                 steps: int, warmup: int = 3, members: int = 1, backend: str = 'torch',
                 graph_input: tuple[int, int] | None = None, threads: int | None = None) -> dict[str, float]:
    """p50 / p99 of ``PolicyRunner.step`` fed ``input_hw`` frames [ms] (and of its forward alone, p50).

    ``backend``: 'torch' or 'onnxruntime' (the random model exported in memory first, not timed).
    ``graph_input``: (H, W) the engine takes, resized to the model's size inside the graph (``PolicyGraph``);
    default the model's size (frames of another size are resized before the engine, as the policy node does).
    """
    torch.manual_seed(0)
    runners = [PolicyRunner(build_act(config.replace(channels_last=False)),
                            Normalizer.identity(config.state_input_dim, config.action_dim), autocast=autocast,
                            channels_last=channels_last, resize=True, backend=backend, input_size=graph_input,
                            threads=threads) for _ in range(members)]
    runner = runners[0] if members == 1 else PolicyAverage(runners)  # exact train --members: their average
    parameters = count_parameters(runners[0].model) * members
    rng = np.random.default_rng(0)
    frames = [{s: rng.integers(0, 256, size=(*input_hw, 3), dtype=np.uint8) for s in config.image_streams}
              for _ in range(4)]
    joints = rng.normal(size=(4, config.state_dim))
    runner.reset()
    for i in range(warmup):
        runner.step(joints[i % 4], frames[i % 4])
    runner.reset()
    times = []
    for i in range(steps):
        start = time.perf_counter()
        runner.step(joints[i % 4], frames[i % 4])
        times.append(time.perf_counter() - start)
    ms = 1e3 * np.asarray(times)
    return {'p50_ms': float(np.percentile(ms, 50)), 'p99_ms': float(np.percentile(ms, 99)),
            'forward_p50_ms': float(1e3 * np.median(runner.forward_times_s[warmup:])), 'steps': steps,
            'parameters': parameters, 'backend': backend,
            'numerics': runner.numerics[0], 'numerics_reason': runner.numerics[1]}


def backbone_batching(config: PolicyConfig, repeats: int) -> dict[str, float]:
    """The backbone over every stream at once (B*N images, as ACT and LeRobot do, and as ``ACT`` runs it) against
    one call per stream: median forward [ms] of each at batch 1 (random weights, fp32)."""
    torch.manual_seed(0)
    backbone = build_act(config.replace(channels_last=False)).backbone.eval()
    images = torch.randn(config.num_streams, 3, config.image_height, config.image_width)
    with torch.no_grad():
        shared = median_time(lambda: backbone(images), repeats, warmup=1)
        apart = median_time(lambda: [backbone(images[i:i + 1]) for i in range(config.num_streams)], repeats,
                            warmup=1)
    return {'batched_ms': 1e3 * shared, 'per_stream_ms': 1e3 * apart, 'streams': config.num_streams}


def train_rate(config: PolicyConfig, repeats: int, warmup: int = 1) -> dict[str, float]:
    """Median time of one training step at ``config.batch_size`` [s], samples per second, a full run [h]."""
    torch.manual_seed(0)
    model = build_act(config)
    model.train()
    optimizer = build_optimizer(model, config)
    b = config.batch_size
    state = torch.randn(b, config.state_input_dim)
    images = torch.randn(b, config.num_streams, 3, config.image_height, config.image_width)
    actions = torch.randn(b, config.chunk_size, config.action_dim)
    pad = torch.zeros(b, config.chunk_size, dtype=torch.bool)

    def one() -> None:
        optimizer.zero_grad(set_to_none=True)
        model.loss(state, images, actions, pad)['loss'].backward()
        optimizer.step()

    step_s = median_time(one, repeats, warmup)
    return {'step_s': step_s, 'samples_per_s': b / step_s, 'batch_size': b,
            'training_steps': config.training_steps, 'full_run_h': step_s * config.training_steps / 3600}


def jittered_chunks(demo: np.ndarray, k: int, lag: int, error: float, rng: np.random.Generator) -> list[np.ndarray]:
    """Chunk of each step: the demonstration's next k actions, shifted by -lag..lag steps, plus offset + drift."""
    padded = np.vstack([demo, np.repeat(demo[-1:], k + lag + 1, axis=0)])
    ramp = np.arange(k)[:, None] / k
    out = []
    for s in range(len(demo)):
        idx = np.clip(np.arange(s, s + k) + int(rng.integers(-lag, lag + 1)), 0, len(padded) - 1)
        out.append(padded[idx] + error * rng.normal(size=(1, demo.shape[1]))
                   + error * rng.normal(size=(1, demo.shape[1])) * ramp)
    return out


def execution_study(bags: list[str], k: int = 30, seeds: int = 4,
                    on_row: Callable[[str, dict], None] | None = None) -> dict[str, dict]:
    """Spectral / tracking error of each of :data:`STUDY_EXECUTIONS` per (jitter, error) case, and the share of
    cases below ACT's ensembling; ``on_row(case, results)`` is called as each case is done."""
    demos = [bagio.load_episode(b, topics=[schema.JOINT_STATES, schema.VALVE_CMD]).valve for b in bags]
    results: dict[str, dict] = {}
    for lag in (1, 2, 3):
        for error in (0.0, 300.0, 800.0):
            spec_err = {s: [] for s in STUDY_EXECUTIONS}
            track = {s: [] for s in STUDY_EXECUTIONS}
            for demo in demos:
                for seed in range(seeds):
                    chunks = jittered_chunks(demo, k, lag, error, np.random.default_rng(seed))
                    for s in STUDY_EXECUTIONS:
                        ens = parse_execution(s).build(k, 0.01, 'ensemble')
                        actions = np.array([ens.update(c if ens.needs_query() else None) for c in chunks])
                        m = em.signal_metrics(actions, demo)
                        spec_err[s].append(em.nanmean(m['hf_spectral_error']))
                        track[s].append(em.nanmean(m['hf_tracking_error']))
            act = np.array(spec_err['ensemble'])
            key = f'+-{lag} steps, {error:.0f} counts'
            results[key] = {s: {'spectral': float(np.mean(spec_err[s])), 'tracking': float(np.mean(track[s])),
                                'below_act': float(np.mean(np.array(spec_err[s]) < act))} for s in STUDY_EXECUTIONS}
            if on_row is not None:
                on_row(key, results[key])
    return results


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('config', help='policy YAML file')
    parser.add_argument('--streams', nargs='+', help='override image_streams')
    parser.add_argument('--threads', type=int, default=None, help='torch threads (default: torch default)')
    parser.add_argument('--repeats', type=int, default=10)
    parser.add_argument('--train', action='store_true', help='also time one training step')
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    config = load_policy_config(args.config)
    if args.streams:
        config = config.replace(image_streams=tuple(args.streams))
    r = forward_latency(config, args.repeats)
    print(f'{args.config}: streams {list(config.image_streams)}, {config.image_height}x{config.image_width}, '
          f'{r["parameters"]:,} parameters (backbone {r["backbone_parameters"]:,}), '
          f'{r["encoder_tokens"]} encoder tokens, threads {torch.get_num_threads()}')
    for label, ms in r['forward_ms'].items():
        print(f'  inference batch 1, {label}: {ms:.1f} ms')
    if args.train:
        t = train_rate(config, max(3, args.repeats // 2), warmup=3)
        print(f'  training step batch {t["batch_size"]}: {1000 * t["step_s"]:.0f} ms -> {t["training_steps"]} steps '
              f'~{t["step_s"] * t["training_steps"] / 60:.1f} min')


if __name__ == '__main__':
    main()
