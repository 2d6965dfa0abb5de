"""Benchmark of the policy on this machine: control-step latency and training throughput. Prints; asserts nothing.

    tools/run.sh python tools/bench_policy.py                  # all cases (paper.yaml training takes minutes)
    tools/run.sh python tools/bench_policy.py --quick          # fewer repeats, no paper.yaml training
    tools/run.sh python tools/bench_policy.py --threads 2 --json bench.json
    tools/run.sh python tools/bench_policy.py --study bags/reach/episode_007 bags/dig_dump/episode_011


Latency: ``PolicyRunner.step`` (image checks and resizing, the model forward, temporal ensembling; ACT's
ensembling queries the model at every step) at batch 1, random weights (latency does not depend on them), for
``params/policy/cpu.yaml`` with 1 and 3 streams fed at its own 96x128 and fed 480x640 frames (resized inside the
step, as the policy node does with camera frames), and as 3 members averaged (``exact train --members 3``, the
reach recipe: 3 forward passes per step), and for ``params/policy/paper.yaml`` at 480x640 in fp32 and in
bf16 autocast + channels-last. p50 / p99 over the timed steps and their ratio to the 100 ms control period.

Training: samples per second of forward + backward + AdamW step at the configuration's batch size on random data
(median step time), for both configurations and 1 and 3 streams.

``--study BAG...`` (instead of the timings): the > 1 Hz spectral and tracking errors of ACT's ensembling, the
execution horizons and open-loop chunks (``exact.policy.eval_execution``) on chunks that hold the recorded valve
commands of the bags with +-LAG steps of timing jitter and a smooth per-chunk error (offset + drift) -- a model
of a policy that predicts the fast content but not its exact timing; 4 seeds per bag.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np
import torch

from exact.constants import CONTROL_PERIOD_S
from exact.policy.act import build_act, build_optimizer, count_parameters
from exact.policy.config import PolicyConfig, load_policy_config
from exact.policy.inference import PolicyAverage, PolicyRunner
from exact.policy.normalize import Normalizer

ROOT = Path(__file__).resolve().parents[1]
CPU, PAPER = ROOT / 'params/policy/cpu.yaml', ROOT / 'params/policy/paper.yaml'
STREAMS = {1: ('camera',), 3: ('camera', 'dig', 'dump')}


def cpu_name() -> str:
    try:
        out = subprocess.run(['lscpu'], capture_output=True, text=True, timeout=5).stdout
    except (OSError, subprocess.SubprocessError):
        return platform.processor() or 'unknown'
    name = next((line.split(':', 1)[1].strip() for line in out.splitlines() if line.startswith('Model name')), '?')
    flags = next((line for line in out.splitlines() if line.startswith('Flags')), '')
    amx = 'AMX' if 'amx_bf16' in flags else 'no AMX'
    avx = 'AVX-512' if 'avx512f' in flags else 'no AVX-512'
    return f'{name} ({avx}, {amx})'


def step_latency(config: PolicyConfig, input_hw: tuple[int, int], autocast: str, channels_last: bool,
                 steps: int, warmup: int = 3, members: int = 1) -> dict[str, float]:
    torch.manual_seed(0)
    runners = [PolicyRunner(build_act(config.replace(channels_last=False)),
                            Normalizer.identity(config.state_input_dim, config.action_dim), autocast=autocast,
                            channels_last=channels_last, resize=True) for _ in range(members)]
    runner = runners[0] if members == 1 else PolicyAverage(runners)  # exact train --members: their average
    model = runners[0].model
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
            'parameters': count_parameters(model) * members}


def train_rate(config: PolicyConfig, repeats: int, warmup: int = 1) -> dict[str, float]:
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

    for _ in range(warmup):
        one()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        one()
        times.append(time.perf_counter() - start)
    step_s = statistics.median(times)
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


def execution_study(bags: list[str], k: int = 30, seeds: int = 4) -> dict[str, dict]:
    from exact.data import bagio, schema
    from exact.policy import eval_metrics as em
    from exact.policy.eval_execution import parse_execution

    demos = [bagio.load_episode(b, topics=[schema.JOINT_STATES, schema.VALVE_CMD]).valve for b in bags]
    specs = ['ensemble', 'horizon:h=2', 'horizon:h=5', 'horizon:h=10', 'off']
    print(f'> 1 Hz spectral / tracking error of the executions, chunk {k}, {len(demos)} recorded valve sequences x '
          f'{seeds} seeds (spectral: lower is better; "<ACT": share of cases below ACT\'s)')
    print(f'{"jitter, error":<20}' + ''.join(f'{s:>24}' for s in specs))
    results: dict[str, dict] = {}
    for lag in (1, 2, 3):
        for error in (0.0, 300.0, 800.0):
            spec_err = {s: [] for s in specs}
            track = {s: [] for s in specs}
            for demo in demos:
                for seed in range(seeds):
                    chunks = jittered_chunks(demo, k, lag, error, np.random.default_rng(seed))
                    for s in specs:
                        ens = parse_execution(s).build(k, 0.01, 'ensemble')
                        actions = np.array([ens.update(c if ens.needs_query() else None) for c in chunks])
                        m = em.signal_metrics(actions, demo)
                        spec_err[s].append(em.nanmean(m['hf_spectral_error']))
                        track[s].append(em.nanmean(m['hf_tracking_error']))
            act = np.array(spec_err['ensemble'])
            key = f'+-{lag} steps, {error:.0f} counts'
            results[key] = {s: {'spectral': float(np.mean(spec_err[s])), 'tracking': float(np.mean(track[s])),
                                'below_act': float(np.mean(np.array(spec_err[s]) < act))} for s in specs}
            print(f'{key:<20}' + ''.join(f'{r["spectral"]:>8.2f}/{r["tracking"]:.2f} <ACT {100 * r["below_act"]:3.0f}%'
                                         for r in results[key].values()), flush=True)
    return results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--threads', type=int, help='torch threads (default: torch\'s)')
    ap.add_argument('--steps', type=int, default=100, help='timed control steps per cpu.yaml case')
    ap.add_argument('--paper-steps', type=int, default=25, help='timed control steps per paper.yaml case')
    ap.add_argument('--train-repeats', type=int, default=5, help='timed training steps (cpu.yaml)')
    ap.add_argument('--paper-train-repeats', type=int, default=2, help='timed training steps (paper.yaml)')
    ap.add_argument('--quick', action='store_true', help='fewer repeats; skip paper.yaml training')
    ap.add_argument('--json', metavar='FILE', help='also write the numbers as JSON')
    ap.add_argument('--study', nargs='+', metavar='BAG', help='run the execution study on these bags instead')
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.study:
        study = execution_study(args.study)
        if args.json:
            Path(args.json).write_text(json.dumps(study, indent=2) + '\n')
        return
    if args.quick:
        args.steps, args.paper_steps, args.train_repeats = 30, 8, 3
    cpu, paper = load_policy_config(CPU), load_policy_config(PAPER)
    period_ms = 1e3 * CONTROL_PERIOD_S
    print(f'CPU: {cpu_name()}; torch {torch.__version__}, {torch.get_num_threads()} threads')

    cases = []
    for n in (1, 3):
        c = cpu.replace(image_streams=STREAMS[n])
        cases.append((f'cpu.yaml {n} stream(s), 96x128 in', c, (96, 128), 'none', False, args.steps, 1))
        cases.append((f'cpu.yaml {n} stream(s), 480x640 in', c, (480, 640), 'none', False, args.steps, 1))
        cases.append((f'cpu.yaml {n} stream(s), 3 members', c, (480, 640), 'none', False, args.steps, 3))
    for n in (1, 3):
        p = paper.replace(image_streams=STREAMS[n])
        cases.append((f'paper.yaml {n} stream(s), fp32', p, (480, 640), 'none', False, args.paper_steps, 1))
        cases.append((f'paper.yaml {n} stream(s), bf16+CL', p, (480, 640), 'bfloat16', True, args.paper_steps, 1))
    results: dict[str, dict] = {'cpu': cpu_name(), 'threads': torch.get_num_threads(), 'latency': {}, 'training': {}}
    print(f'\npolicy step (PolicyRunner.step: resize + forward + ensembling), batch 1; period {period_ms:.0f} ms')
    print(f'{"case":<36}{"params":>11}{"p50 [ms]":>10}{"p99 [ms]":>10}{"fwd p50":>9}{"p50/T":>7}{"p99/T":>7}')
    for label, config, hw, autocast, cl, steps, members in cases:
        r = step_latency(config, hw, autocast, cl, steps, members=members)
        results['latency'][label] = r
        print(f'{label:<36}{r["parameters"]:>11,}{r["p50_ms"]:>10.1f}{r["p99_ms"]:>10.1f}{r["forward_p50_ms"]:>9.1f}'
              f'{r["p50_ms"] / period_ms:>7.2f}{r["p99_ms"] / period_ms:>7.2f}', flush=True)

    train_cases = [(f'cpu.yaml {n} stream(s)', cpu.replace(image_streams=STREAMS[n]), args.train_repeats)
                   for n in (1, 3)]
    if not args.quick:
        train_cases += [(f'paper.yaml {n} stream(s)', paper.replace(image_streams=STREAMS[n]),
                         args.paper_train_repeats) for n in (1, 3)]
    print('\ntraining step (forward + backward + AdamW), random data')
    print(f'{"case":<36}{"batch":>6}{"step [s]":>10}{"samples/s":>11}{"steps":>8}{"full run [h]":>14}')
    for label, config, repeats in train_cases:
        r = train_rate(config, repeats)
        results['training'][label] = r
        print(f'{label:<36}{r["batch_size"]:>6}{r["step_s"]:>10.2f}{r["samples_per_s"]:>11.1f}'
              f'{r["training_steps"]:>8}{r["full_run_h"]:>14.2f}', flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + '\n')


if __name__ == '__main__':
    main()
