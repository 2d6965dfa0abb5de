"""Trace one closed-loop start of a policy on several plants, step by step, to see where their episodes part.

A campaign's tables give each episode's outcome and length; when the machine and the prediction agree on the
outcome but not on the length (or the outcome), this runs the same start on each plant and keeps what the episode
record does not: the task's criterion quantity at every step (soil in the dump zone, or the tip's distance to its
target), every joint's speed, the valve commands. Writes OUT/trace.json and OUT/trace.png:

    tools/run.sh python tools/episode_trace.py --policy params/policies/dig_dump_cpu --seed 1000015 \\
        --plant machine=cold --plant fitted=docs/pretest/runs/campaign12_dd48/final_pretest_cold_1000015/fitted.yaml \\
        --execution ensemble:m=0.01 --backend onnxruntime --threads 1 --render-resolution 96x128 \\
        -o docs/pretest/trace_cold_1000015

The plants are simulator plants (a name or a valve-model YAML), so a fitted model and the stand-in it was fitted
to can be put side by side; no ROS, no DDS.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from exact.constants import JOINT_NAMES, NEUTRAL
from exact.operators import criteria
from exact.policy.eval.evaluate import Row, load_policy
from exact.policy.eval.protocols import ClosedLoop, ClosedLoopConfig
from exact.policy.execution import parse_execution


def criterion_value(task: str, sim: Any) -> float:
    """The quantity the task's criterion judges: the tip's distance to the cone top for reach [m], the soil in the
    dump zone for the dig tasks [m^3] (dig_dump_return's return pose is judged too, at the end)."""
    if task == 'reach':
        return float(criteria.evaluate(task, sim, sim.tip(), 0).tip_error)
    return float(sim.dumped_volume())


def trace(policy: Any, plant: str, seed: int, execution: str, runtime: dict[str, Any],
          resolution: tuple[int, int] | None, max_steps: int | None = None, progress: bool = True) -> dict[str, Any]:
    """One start of ``policy`` on ``plant``: the episode's outcome and its per-step record."""
    cfg = policy.checkpoint.config
    loop = ClosedLoop(policy.task, ClosedLoopConfig(episodes=1, seed_base=seed, plant=plant,
                                                    render_resolution=resolution, max_steps=max_steps),
                      cfg.image_streams, cfg.action_mode, (cfg.image_height, cfg.image_width))
    row = Row('act', 'act', policy.checkpoint, parse_execution(execution), policy.members, dict(runtime))
    rec: dict[str, list] = {'criterion': [], 'q': [], 'qdot': []}
    bar = tqdm(total=loop.max_steps, desc=Path(plant).name, unit='step', disable=not progress, dynamic_ncols=True)

    def on_step(step: int, info: Any, sim: Any) -> None:
        rec['criterion'].append(criterion_value(policy.task, sim))
        rec['q'].append(sim.q.tolist())
        rec['qdot'].append(np.asarray(info.qdot, dtype=float).tolist())
        bar.update(1)

    ep = loop.run_episode(row.runner('cpu'), 0, on_step=on_step)
    bar.close()
    return {'plant': plant, **ep.summary(), 'valves': ep.valves.tolist(), **rec}


def plot(task: str, traces: dict[str, dict[str, Any]], still_speed: float, path: Path) -> None:
    """Criterion quantity, fastest joint and the valve of the joint that moved last, per plant."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    longest = max(traces.values(), key=lambda t: t['steps'])
    moving = np.abs(np.array(longest['qdot'])) >= still_speed
    joint = int(np.argmax([np.max(np.nonzero(moving[:, j])[0], initial=-1) for j in range(moving.shape[1])]))
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for name, t in traces.items():
        steps = np.arange(1, t['steps'] + 1)
        done = f', done at {t["done_step"]}' if t['done_step'] is not None else ', not done'
        line = ax[0].plot(steps, t['criterion'], label=f'{name}: {t["steps"]} steps{done}')[0]
        if t['done_step'] is not None:
            for a in ax:
                a.axvline(t['done_step'], color=line.get_color(), ls='--', lw=0.8)
        ax[1].plot(steps, np.abs(np.array(t['qdot'])).max(axis=1), lw=0.7, color=line.get_color())
        ax[2].plot(steps, np.array(t['valves'])[:, joint] - NEUTRAL, lw=0.7, color=line.get_color())
    limit = criteria.REACH_TOLERANCE if task == 'reach' else criteria.DUMP_MIN_VOLUME
    ax[0].axhline(limit, ls=':', c='k')
    ax[0].set_ylabel('tip error [m]' if task == 'reach' else 'soil in the dump zone [m^3]')
    ax[0].legend(fontsize=8)
    ax[1].axhline(still_speed, ls=':', c='k')
    ax[1].set_yscale('log')
    ax[1].set_ylabel('fastest joint [rad/s]')
    ax[2].set_ylabel(f'{JOINT_NAMES[joint]} valve - neutral [counts]')
    ax[2].set_xlabel('step (0.1 s)')
    fig.suptitle(f'{task}, start {longest["seed"]}: dashed, the step the task was done')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def parse_plants(specs: list[str]) -> dict[str, str]:
    """``NAME=PLANT`` (or a bare PLANT, named after itself) -> {name: plant}; a name twice is an error."""
    out: dict[str, str] = {}
    for spec in specs:
        name, _, plant = spec.rpartition('=')
        name = name or Path(plant).stem
        if not plant or name in out:
            raise SystemExit(f'--plant: expected distinct NAME=PLANT, got {spec!r}')
        out[name] = plant
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--policy', required=True, help='policy run, export or checkpoint (as exact eval --checkpoint)')
    ap.add_argument('--plant', action='append', required=True, help='NAME=PLANT (a plant name or YAML); repeat')
    ap.add_argument('--seed', type=int, default=1_000_000, help='the start (seed of exact eval --seed-base)')
    ap.add_argument('--execution', default='config', help="chunk execution (default: the checkpoint's own)")
    ap.add_argument('--backend', choices=('torch', 'onnxruntime'), default='torch')
    ap.add_argument('--threads', type=int, default=None)
    ap.add_argument('--render-resolution', default=None, help='HxW (default: the policy input size)')
    ap.add_argument('--max-steps', type=int, default=None, help="step limit (default: the task's)")
    ap.add_argument('-o', '--out', required=True, help='output folder (trace.json, trace.png)')
    ap.add_argument('--no-progress', action='store_true')
    args = ap.parse_args(argv)
    plants = parse_plants(args.plant)
    resolution = tuple(int(v) for v in args.render_resolution.split('x')) if args.render_resolution else None
    policy = load_policy(args.policy)
    runtime = {'backend': args.backend, 'threads': args.threads, 'autocast': None, 'input_size': None}
    traces = {name: trace(policy, plant, args.seed, args.execution, runtime, resolution, args.max_steps,
                          not args.no_progress) for name, plant in plants.items()}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'trace.json').write_text(json.dumps({'task': policy.task, 'policy': args.policy, 'traces': traces}))
    plot(policy.task, traces, ClosedLoopConfig().still_speed, out / 'trace.png')
    for name, t in traces.items():
        print(f'{name:<12} {t["plant"]}: {"success" if t["success"] else "failure"}, {t["steps"]} steps '
              f'({t["reason"]}), task done at step {t["done_step"]}')
    print(f'wrote {out / "trace.json"} and {out / "trace.png"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
