"""Benchmark of the policy on this machine: control-step latency and training throughput. Prints; asserts nothing.

    tools/run.sh python tools/bench_policy.py                  # all cases (paper.yaml training takes minutes)
    tools/run.sh python tools/bench_policy.py --quick          # fewer repeats, no paper.yaml training
    tools/run.sh python tools/bench_policy.py --threads 2 --json bench.json
    tools/run.sh python tools/bench_policy.py --study bags/reach/episode_007 bags/dig_dump/episode_011

The cases of the README's table, measured by ``exact.policy.benchmark`` (the implementation; this is its command
line and its tables).

Latency: ``PolicyRunner.step`` at batch 1, random weights, for ``params/policy/cpu.yaml`` with 1 and 3 streams fed
at its own 96x128 and fed 480x640 frames (resized inside the step, as the policy node does with camera frames),
and as 3 members averaged (``exact train --members 3``, the reach recipe: 3 forward passes per step), and for
``params/policy/paper.yaml`` at 480x640 in fp32 and in bf16 autocast + channels-last. p50 / p99 over the timed
steps and their ratio to the 100 ms control period.

Training: samples per second of forward + backward + AdamW step at the configuration's batch size on random data
(median step time), for both configurations and 1 and 3 streams.

``--study BAG...`` (instead of the timings): ``exact.policy.benchmark.execution_study`` on the bags, chunk 30,
4 seeds per bag.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from exact.constants import CONTROL_PERIOD_S
from exact.policy.benchmark import STUDY_EXECUTIONS, cpu_name, execution_study, step_latency, train_rate
from exact.policy.config import load_policy_config

ROOT = Path(__file__).resolve().parents[1]
CPU, PAPER = ROOT / 'params/policy/cpu.yaml', ROOT / 'params/policy/paper.yaml'
STREAMS = {1: ('camera',), 3: ('camera', 'dig', 'dump')}


def study(bags: list[str], k: int = 30, seeds: int = 4) -> dict[str, dict]:
    print(f'> 1 Hz spectral / tracking error of the executions, chunk {k}, {len(bags)} recorded valve sequences x '
          f'{seeds} seeds (spectral: lower is better; "<ACT": share of cases below ACT\'s)')
    print(f'{"jitter, error":<20}' + ''.join(f'{s:>24}' for s in STUDY_EXECUTIONS))

    def row(key: str, results: dict) -> None:
        print(f'{key:<20}' + ''.join(f'{r["spectral"]:>8.2f}/{r["tracking"]:.2f} <ACT {100 * r["below_act"]:3.0f}%'
                                     for r in results.values()), flush=True)

    return execution_study(bags, k, seeds, on_row=row)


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
        results = study(args.study)
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=2) + '\n')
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
