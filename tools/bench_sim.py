"""Benchmark and acceptance numbers of the virtual excavator. Prints; asserts nothing.

    tools/run.sh python tools/bench_sim.py                 # dynamics, rendering, 50-seed operator success
    tools/run.sh python tools/bench_sim.py --table1        # + wall time of the full Table I data set
    tools/run.sh python tools/bench_sim.py --table1 --resolution 96x128
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time

import numpy as np
from tqdm import tqdm

from exact.operators.tasks import PAPER_TABLE1, TASKS, ScriptedOperator
from exact.sim.episode import run_episode
from exact.sim.excavator import SimConfig, VirtualExcavator
from exact.sim.generate import generate, parse_resolution


def rate(fn, n: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--seeds', type=int, default=50)
    ap.add_argument('--table1', action='store_true', help='also time generating the full Table I data set')
    ap.add_argument('--resolution', type=parse_resolution, default=(480, 640))
    ap.add_argument('--workers', type=int, default=2)
    args = ap.parse_args()

    sim = VirtualExcavator(SimConfig(resolution=(480, 640)))
    print('== dynamics + soil (no rendering)')
    op = ScriptedOperator('dig_dump', sim)
    t0 = time.perf_counter()
    steps = 0
    for s in range(5):
        steps += run_episode('dig_dump', sim, op, np.random.default_rng(s), render=False).outcome.steps
    dt = time.perf_counter() - t0
    print(f'  dig_dump episodes incl. operator: {steps / dt:,.0f} steps/s ({steps} steps)')
    sim.reset(np.array([0.0, 0.3, 1.4, 0.8]))
    valve = np.array([9500.0, 7000.0, 9000.0, 9000.0])
    print(f'  simulator step alone (plant + limits + soil): {rate(lambda: sim.step(valve), 2000):,.0f} steps/s')

    print('== sensors at 480x640')
    sim.reset(np.array([0.1, 0.4, 1.4, 0.8]))
    s = sim.sensors
    print(f'  camera render: {rate(lambda: s.camera.render(sim.terrain, sim.q), 20):.1f} frames/s')
    print(f'  LiDAR scan ({s.lidar.config.channels}x{s.lidar.config.azimuth_samples}): '
          f'{rate(lambda: s.lidar.scan(sim.terrain, sim.q), 10):.1f} scans/s')
    pts = s.lidar.scan(sim.terrain, sim.q).world_points()
    print(f'  dig+dump elevation images from {len(pts)} points: {rate(lambda: s.mapper.images(pts), 20):.1f} /s')
    print(f'  everything a dig-task step records: {rate(lambda: sim.observe(), 10):.1f} steps/s')

    print(f'== scripted operators, {args.seeds} seeds, realistic plant')
    for task in TASKS:
        op = ScriptedOperator(task, sim)
        ok, lengths = 0, []
        for seed in tqdm(range(args.seeds), desc=task, leave=False):
            o = run_episode(task, sim, op, np.random.default_rng(10_000 + seed), render=False).outcome
            ok += o.success
            lengths.append(o.steps)
        print(f'  {task:<16} success {ok}/{args.seeds} = {100 * ok / args.seeds:.0f} %, '
              f'mean length {np.mean(lengths):.1f} steps (paper {PAPER_TABLE1[task][1]})')

    if args.table1:
        h, w = args.resolution
        print(f'== full Table I data set at {h}x{w}, {args.workers} workers')
        tmp = tempfile.mkdtemp(prefix='exact-table1-')
        try:
            total = 0.0
            for task in TASKS:
                t0 = time.perf_counter()
                res = generate(task, None, f'{tmp}/{task}', resolution=(h, w), workers=args.workers)
                wall = time.perf_counter() - t0
                total += wall
                size = sum(f.stat().st_size for f in __import__('pathlib').Path(f'{tmp}/{task}').rglob('*'))
                print(f'  {task:<16} {len(res)} episodes, mean {np.mean([r.steps for r in res]):.1f} steps, '
                      f'{sum(r.success for r in res)}/{len(res)} ok, {wall:.1f} s, {size / 1e6:.0f} MB')
            print(f'  total wall time: {total:.1f} s')
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == '__main__':
    main()
