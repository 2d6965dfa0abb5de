"""Measure parameter count, inference latency and training-step time of a policy configuration.

    python -m exact.policy.benchmark params/policy/cpu.yaml [--streams camera dig dump] [--threads 2]

Prints the median forward time at batch 1 (fp32 NCHW, fp32 channels-last, bf16 autocast + channels-last) and,
with ``--train``, the median time of one optimisation step at the configured batch size. Random weights and
inputs: latency does not depend on the values.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time

import torch

from exact.policy.act import build_act, build_optimizer, count_parameters
from exact.policy.config import load_policy_config


def _median_time(fn, repeats: int, warmup: int = 5) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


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
    torch.manual_seed(0)
    model = build_act(config.replace(channels_last=False))
    print(f'{args.config}: streams {list(config.image_streams)}, {config.image_height}x{config.image_width}, '
          f'{count_parameters(model):,} parameters (backbone {count_parameters(model.backbone):,}), '
          f'{config.tokens_per_stream * config.num_streams + 2} encoder tokens, threads {torch.get_num_threads()}')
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

        print(f'  inference batch 1, {label}: {1000 * _median_time(forward, args.repeats):.1f} ms')
    if args.train:
        model.set_channels_last(config.channels_last)
        model.train()
        batch = config.batch_size
        optimizer = build_optimizer(model, config)
        s = torch.randn(batch, config.state_input_dim)
        im = torch.randn(batch, config.num_streams, 3, config.image_height, config.image_width)
        act = torch.randn(batch, config.chunk_size, config.action_dim)
        pad = torch.zeros(batch, config.chunk_size, dtype=torch.bool)

        def train_step() -> None:
            optimizer.zero_grad(set_to_none=True)
            model.loss(s, im, act, pad)['loss'].backward()
            optimizer.step()

        step_s = _median_time(train_step, max(3, args.repeats // 2), warmup=3)
        print(f'  training step batch {batch}: {1000 * step_s:.0f} ms -> {config.training_steps} steps '
              f'~{step_s * config.training_steps / 60:.1f} min')


if __name__ == '__main__':
    main()
