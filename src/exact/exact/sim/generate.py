"""Generate demonstration bags with the virtual excavator: ``exact generate --task TASK --episodes N --out DIR``.

Each episode is one bag in the schema (``exact.data.schema``) driven by the task's scripted operator on the
realistic plant (or ``--plant FILE``), or, for robust training, each on a machine of its own drawn from a plant
family (``--plant-family realistic``: ``exact.hydraulics.family``; each drawn plant is written to
``DIR/plants/episode_NNN.yaml`` and its draw recorded in ``generate.json``).
Defaults reproduce the paper's Table I (episodes per task; mean episode
lengths within 10 %). A statistics table against Table I is printed at the end and ``DIR/generate.json``
records the configuration, the per-episode seeds and outcomes.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from exact.hydraulics import DEFAULT_PLANT
from exact.operators.tasks import PAPER_TABLE1, TASKS


@dataclass
class EpisodeSummary:
    index: int
    bag: str | None
    seed: int
    steps: int
    success: bool
    detail: str
    dumped: float
    volume_error: float
    wall_s: float
    plant: str = ''                                  # the plant it ran on (a drawn one: DIR/plants/...)
    plant_draw: dict | None = None                   # with --plant-family: the drawn values


def parse_resolution(text: str) -> tuple[int, int]:
    """'480x640' -> (480, 640)."""
    try:
        h, w = (int(v) for v in text.lower().split('x'))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f'resolution must look like 480x640, got {text!r}') from exc
    if h < 8 or w < 8:
        raise argparse.ArgumentTypeError(f'resolution must be at least 8x8, got {text!r}')
    return h, w


_WORKER: dict = {}


def _episode(args: tuple) -> EpisodeSummary:
    """Run one episode (in a worker process: the simulator is built once per process)."""
    task, index, seed, out, plant, resolution, render, lidar_every, lidar_beams = args
    from exact.operators.tasks import ScriptedOperator
    from exact.sim.episode import run_episode
    from exact.sim.excavator import SimConfig, VirtualExcavator

    key = (task, plant, resolution, lidar_beams)
    if _WORKER.get('key') != key:
        sim = VirtualExcavator(SimConfig(plant=plant, resolution=resolution, lidar_beams=lidar_beams))
        _WORKER.update(key=key, sim=sim, op=ScriptedOperator(task, sim))
    sim, op = _WORKER['sim'], _WORKER['op']
    bag = None if out is None else str(Path(out) / f'episode_{index:03d}')
    t0 = time.perf_counter()
    log = run_episode(task, sim, op, np.random.default_rng(seed), bag=bag, render=render, lidar_every=lidar_every)
    o = log.outcome
    return EpisodeSummary(index, bag, seed, o.steps, o.success, o.detail, o.dumped, o.volume_error,
                          time.perf_counter() - t0, str(plant))


def generate(task: str, episodes: int | None = None, out: str | Path | None = None, plant: str = DEFAULT_PLANT,
             seed: int = 0, resolution: tuple[int, int] = (480, 640), workers: int = 1, render: bool = True,
             lidar_every: int = 10, progress: bool = True, overwrite: bool = False,
             lidar_beams: tuple[int, int] | None = None, plant_family: str | None = None) -> list[EpisodeSummary]:
    """Generate ``episodes`` episodes of ``task`` (default: Table I's count) into ``out`` (None: no bags).

    ``plant_family`` (a family name or YAML): each episode on a plant drawn from it (reproducibly from the
    episode's seed) instead of ``plant``.
    """
    import tempfile

    from tqdm import tqdm

    if task not in TASKS:
        raise ValueError(f'unknown task {task!r}; known: {list(TASKS)}')
    n = PAPER_TABLE1[task][0] if episodes is None else int(episodes)
    if n < 1:
        raise ValueError(f'episodes must be >= 1, got {n}')
    if out is not None:
        out = Path(out)
        existing = sorted(out.glob('episode_*')) if out.exists() else []
        if existing and not overwrite:
            raise FileExistsError(f'{out} already holds {len(existing)} episode bags (use --overwrite)')
        import shutil

        for p in existing + ([out / 'plants'] if (out / 'plants').is_dir() else []):
            shutil.rmtree(p)
        out.mkdir(parents=True, exist_ok=True)
    seeds = [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(n)]
    plants, draws = [plant] * n, [None] * n
    if plant_family is not None:
        plants, draws = _drawn_plants(plant_family, seeds, out if out is not None else Path(tempfile.mkdtemp()))
    jobs = [(task, i, seeds[i], None if out is None else str(out), plants[i], tuple(resolution), render, lidar_every,
             None if lidar_beams is None else tuple(lidar_beams)) for i in range(n)]
    results: list[EpisodeSummary] = []
    bar = tqdm(total=n, desc=f'generate {task}', unit='episode', disable=not progress)
    try:
        if workers > 1:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context('spawn')) as pool:
                for r in pool.map(_episode, jobs):
                    results.append(r)
                    bar.update(1)
                    bar.set_postfix(steps=r.steps, ok=sum(x.success for x in results))
        else:
            for job in jobs:
                r = _episode(job)
                results.append(r)
                bar.update(1)
                bar.set_postfix(steps=r.steps, ok=sum(x.success for x in results))
    finally:
        bar.close()
    results.sort(key=lambda r: r.index)
    for r in results:
        r.plant_draw = draws[r.index]
    return results


def _drawn_plants(family: str, seeds: list[int], folder: Path) -> tuple[list[str], list[dict]]:
    """One plant of ``family`` per episode seed, written to ``folder/plants/episode_NNN.yaml``."""
    from exact.hydraulics.family import PlantFamily

    fam = PlantFamily.load(family)
    paths, draws = [], []
    for i, s in enumerate(seeds):
        drawn = fam.sample(np.random.default_rng([s, 0x9A1]))  # its own stream: the episode's is the operator's
        paths.append(str(fam.write(drawn, folder / 'plants' / f'episode_{i:03d}.yaml')))
        draws.append(drawn)
    return paths, draws


def stats_table(task: str, results: list[EpisodeSummary]) -> str:
    """Data statistics against the paper's Table I, as a text table."""
    n_paper, len_paper = PAPER_TABLE1[task]
    lengths = np.array([r.steps for r in results])
    mean = float(lengths.mean())
    rows = [
        f'{"task":<18}{"episodes":>9}{"paper":>7}{"mean length":>13}{"paper":>8}{"diff":>8}'
        f'{"min":>6}{"max":>6}{"success":>9}',
        f'{task:<18}{len(results):>9}{n_paper:>7}{mean:>13.1f}{len_paper:>8.1f}'
        f'{100 * (mean - len_paper) / len_paper:>+7.1f}%{lengths.min():>6}{lengths.max():>6}'
        f'{sum(r.success for r in results):>5}/{len(results)}',
    ]
    return '\n'.join(rows)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--task', required=True, choices=TASKS, help='what the scripted operator demonstrates')
    p.add_argument('--episodes', type=int, default=None, help="episodes (default: the paper's Table I count)")
    p.add_argument('--out', required=True, help='output directory (one bag per episode)')
    p.add_argument('--plant', default=DEFAULT_PLANT, help=f'valve model: plant name or YAML (default {DEFAULT_PLANT})')
    p.add_argument('--plant-family', default=None, metavar='FAMILY',
                   help='robust training: each episode on its own plant drawn from this family (a name in '
                   "params/plants/families, e.g. 'realistic', or a YAML); replaces --plant")
    p.add_argument('--seed', type=int, default=0, help='seed of the episodes\' start states and operators '
                   '(default 0; episode i draws its own seed from it)')
    p.add_argument('--resolution', type=parse_resolution, default=(480, 640), metavar='HxW',
                   help='camera and elevation image size (default 480x640, the paper\'s)')
    p.add_argument('--workers', type=int, default=min(2, os.cpu_count() or 1), help='processes (default 2)')
    p.add_argument('--lidar-every', type=int, default=10, help='record the point cloud every N steps (0: never)')
    p.add_argument('--lidar-beams', type=parse_resolution, default=None, metavar='CHANNELSxCOLUMNS',
                   help='LiDAR beams x azimuth samples (default: the sensors file, 128x1024)')
    p.add_argument('--no-render', action='store_true', help='joints and valves only (model-fitting bags)')
    p.add_argument('--overwrite', action='store_true', help='replace episode bags already in --out')


def _relative(bag: str | Path, out: str | Path) -> str:
    """A bag's path as generate.json records it: relative to the file's folder (no temporary or home paths)."""
    try:
        return Path(bag).resolve().relative_to(Path(out).resolve()).as_posix()
    except ValueError:
        return Path(bag).name


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    if args.plant_family is not None and args.plant != DEFAULT_PLANT:
        raise SystemExit('exact generate: give --plant or --plant-family, not both (a family names its base plant)')
    results = generate(args.task, args.episodes, args.out, args.plant, args.seed, args.resolution, args.workers,
                       not args.no_render, args.lidar_every, overwrite=args.overwrite, lidar_beams=args.lidar_beams,
                       plant_family=args.plant_family)
    wall = time.perf_counter() - t0
    print(stats_table(args.task, results))
    failed = [r for r in results if not r.success]
    for r in failed:
        print(f'  episode {r.index} (seed {r.seed}) did not succeed: {r.detail}')
    n = len(results)
    print(f"{n} bag{'s' if n != 1 else ''} in {args.out}, {sum(r.steps for r in results)} steps, {wall:.1f} s")
    meta = {'task': args.task, 'plant': args.plant, 'plant_family': args.plant_family, 'seed': args.seed,
            'resolution': list(args.resolution),
            'render': not args.no_render, 'wall_s': wall,
            'episodes': [{**asdict(r), 'bag': _relative(r.bag, args.out),
                          'plant': _relative(r.plant, args.out) if r.plant_draw else r.plant} for r in results]}
    (Path(args.out) / 'generate.json').write_text(json.dumps(meta, indent=1))
    return 0
