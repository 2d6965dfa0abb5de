"""Benchmark of the policy on this machine: control-step latency and training throughput. Prints; asserts nothing.

    tools/run.sh python tools/bench_policy.py                  # all cases (paper.yaml training takes minutes)
    tools/run.sh python tools/bench_policy.py --quick          # fewer repeats, no paper.yaml training
    tools/run.sh python tools/bench_policy.py --threads 2 --json bench.json
    tools/run.sh python tools/bench_policy.py --study bags/reach/episode_007 bags/dig_dump/episode_011

The cases of the README's table, measured by ``exact.policy.benchmark`` (the implementation; this is its command
line and its tables).

Latency: ``PolicyRunner.step`` at batch 1, random weights, on both backends (torch eager with the numeric mode
``auto`` picks on this CPU, and onnxruntime on an in-memory ONNX export of the same graph): ``cpu.yaml`` with 1 and
3 streams, 1 and 3 members (``exact train --members 3``, the reach recipe) at its 96x128, and fed the paper's
480x640 frames with the 5x area resize inside the graph; ``paper.yaml`` at 480x640 as the paper (ResNet-18 on the
full frames, 300 tokens per stream) and with the onboard lever, a 4x area resize inside the graph (the model at
120x160, 20 tokens per stream), with GroupNorm and with a BatchNorm backbone (eval mode: folded into the convolutions
by onnxruntime). p50 / p99 over the timed steps and their ratio to the 100 ms control period. Also: the backbone
batched over the 3 streams against one call per stream, and the forward time of each numeric mode.

Training: samples per second of forward + backward + AdamW step at the configuration's batch size on random data
(median step time), for both configurations, 1 and 3 streams (paper.yaml at 120x160 and, without --quick, 480x640).

``--study BAG...`` (instead of the timings): ``exact.policy.benchmark.execution_study`` on the bags, chunk 30,
4 seeds per bag.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from exact.constants import CONTROL_PERIOD_S
from exact.policy import benchmark as pb
from exact.policy.benchmark import STUDY_EXECUTIONS, cpu_name, execution_study, step_latency, train_rate
from exact.policy.config import load_policy_config
from exact.policy.runtime import BACKENDS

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


def latency_cases(cpu, paper, args) -> list[tuple]:
    """(label, config, frames fed (H, W), graph input (H, W) or None, steps, members) of the latency table."""
    cases = []
    for n, members in ((1, 1), (1, 3), (3, 1), (3, 3)):
        c = cpu.replace(image_streams=STREAMS[n])
        cases.append((f'cpu.yaml {n} stream(s), {members} member(s), 96x128', c, (96, 128), None, args.steps,
                      members))
    for n in (1, 3):  # the paper's frames into the cpu.yaml model: area resize (5x) inside the graph
        cases.append((f'cpu.yaml {n} stream(s), 3 members, 480x640 in-graph', cpu.replace(image_streams=STREAMS[n]),
                      (480, 640), (480, 640), args.steps, 3))
    for n in (1, 3):
        p = paper.replace(image_streams=STREAMS[n])
        cases.append((f'paper.yaml {n} stream(s), 480x640', p, (480, 640), None, args.full_steps, 1))
        small = p.replace(image_height=120, image_width=160)  # the onboard lever: 4x area resize inside the graph
        cases.append((f'paper.yaml {n} stream(s), 480x640 in-graph -> 120x160', small, (480, 640), (480, 640),
                      args.paper_steps, 1))
    frozen = paper.replace(image_streams=STREAMS[3], image_height=120, image_width=160, backbone_norm='batch')
    cases.append(('paper.yaml 3 streams, 480x640 -> 120x160, BatchNorm', frozen, (480, 640), (480, 640),
                  args.paper_steps, 1))
    return cases


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--threads', type=int, help='torch threads (default: torch\'s)')
    ap.add_argument('--steps', type=int, default=100, help='timed control steps per cpu.yaml case')
    ap.add_argument('--paper-steps', type=int, default=30, help='timed control steps per paper.yaml case at the '
                    'onboard size (120x160 model)')
    ap.add_argument('--full-steps', type=int, default=8, help='timed control steps per full-size paper.yaml case')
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
        args.steps, args.paper_steps, args.full_steps, args.train_repeats = 30, 10, 3, 3
    cpu, paper = load_policy_config(CPU), load_policy_config(PAPER)
    period_ms = 1e3 * CONTROL_PERIOD_S
    print(f'CPU: {cpu_name()}; torch {torch.__version__}, {torch.get_num_threads()} threads')
    results: dict[str, dict] = {'cpu': cpu_name(), 'threads': torch.get_num_threads(), 'latency': {}, 'training': {},
                                'backbone_batching': {}}
    print(f'\npolicy step (PolicyRunner.step: image preparation + forward + ensembling), batch 1; period '
          f'{period_ms:.0f} ms; torch numerics: auto (the choice in the last column)')
    print(f'{"case":<52}{"params":>11}{"p50 [ms]":>10}{"p99 [ms]":>10}{"fwd p50":>9}{"p50/T":>7}{"p99/T":>7}  numerics')
    for label, config, hw, graph_in, steps, members in latency_cases(cpu, paper, args):
        for backend in BACKENDS:
            r = step_latency(config, hw, 'auto', config.channels_last, steps, members=members, backend=backend,
                             graph_input=graph_in, threads=torch.get_num_threads())
            results['latency'][f'{label} [{backend}]'] = r
            print(f'{label + " [" + backend + "]":<52}{r["parameters"]:>11,}{r["p50_ms"]:>10.1f}{r["p99_ms"]:>10.1f}'
                  f'{r["forward_p50_ms"]:>9.1f}{r["p50_ms"] / period_ms:>7.2f}{r["p99_ms"] / period_ms:>7.2f}  '
                  f'{r["numerics"]}', flush=True)
    print('\nbackbone over the 3 streams: one batched call (as ACT / LeRobot, and ExACT) vs one call per stream, fp32')
    for label, config in (('paper.yaml 480x640', paper.replace(image_streams=STREAMS[3])),
                          ('paper.yaml 120x160', paper.replace(image_streams=STREAMS[3], image_height=120,
                                                                 image_width=160))):
        r = pb.backbone_batching(config, 3 if config.image_height > 200 else 10)
        results['backbone_batching'][label] = r
        print(f'  {label}: batched {r["batched_ms"]:.1f} ms, per stream {r["per_stream_ms"]:.1f} ms '
              f'(ratio {r["per_stream_ms"] / r["batched_ms"]:.2f})', flush=True)

    onboard = paper.replace(image_streams=STREAMS[1], image_height=120, image_width=160)
    fwd = pb.forward_latency(onboard, 5)
    results['numerics'] = fwd['forward_ms']
    print('\nnumeric modes, paper.yaml 1 stream at 120x160, forward alone: '
          + ', '.join(f'{k} {v:.1f} ms' for k, v in fwd['forward_ms'].items()), flush=True)

    train_cases = [(f'cpu.yaml {n} stream(s)', cpu.replace(image_streams=STREAMS[n]), args.train_repeats)
                   for n in (1, 3)]
    train_cases += [(f'paper.yaml {n} stream(s), 120x160', paper.replace(image_streams=STREAMS[n], image_height=120,
                                                                         image_width=160), args.paper_train_repeats)
                    for n in (1, 3)]
    if not args.quick:
        train_cases += [(f'paper.yaml {n} stream(s), 480x640', paper.replace(image_streams=STREAMS[n]),
                         args.paper_train_repeats) for n in (1, 3)]
    print('\ntraining step (forward + backward + AdamW), random data')
    print(f'{"case":<40}{"batch":>6}{"step [s]":>10}{"samples/s":>11}{"steps":>8}{"full run [h]":>14}')
    for label, config, repeats in train_cases:
        r = train_rate(config, repeats)
        results['training'][label] = r
        print(f'{label:<40}{r["batch_size"]:>6}{r["step_s"]:>10.2f}{r["samples_per_s"]:>11.1f}'
              f'{r["training_steps"]:>8}{r["full_run_h"]:>14.2f}', flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + '\n')


if __name__ == '__main__':
    main()
