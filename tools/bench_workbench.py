#!/usr/bin/env python3
"""Benchmark and must-show checks of the valve-model workbench (``exact model``).

    tools/run.sh python tools/bench_workbench.py                 # fit + diagnose on the full Table I data
    tools/run.sh python tools/bench_workbench.py --data DIR      # ... on bags already in DIR (reused)
    tools/run.sh python tools/bench_workbench.py --must-show     # hidden-effect rates, 10 draws per effect

Benchmark: the Table I data (8 reach + 12 dig_dump + 12 dig_dump_return episodes, about 10,000 samples, 4
joints) generated with the virtual excavator on the realistic plant (``exact.sim.generate``, no images), then
timed: loading the bags, ``fit`` of the linear model and ``diagnose`` with every candidate effect. Aim: fit +
diagnose under 10 s.

The bags carry ``/excavator/oil_temperature`` (generated since issue 14): it is read as the signal
``oil_temperature`` and diagnose tests it (and ``time``) and fits the oil-temperature candidate.

Must-show (``exact.workbench.scenarios``): for each hidden effect (the six of the library, a fractional delay and
an oil-temperature dependence), N random draws of its parameters and of the
operator's commands (an identification session on the virtual excavator, paper_linear plant + sensor
noise), diagnosed from the linear model; prints per draw and the rates: ranked first, error cut >= 5x, fitted
parameter within 10 %. Then two hidden effects on one joint found one per round, and paper_linear data
(nothing hidden): nothing missing, Eq. 1 recovered within 1 %.
"""

from __future__ import annotations

import os

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')  # small dense problems: threads only contend on shared cores

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402


def cpu() -> str:
    """The machine the numbers come from: CPU model, cores, load average (e.g. 'AMD EPYC, 2 cores, load 1.2')."""
    name = 'unknown CPU'
    try:
        name = next(line.split(':', 1)[1].strip() for line in Path('/proc/cpuinfo').read_text().splitlines()
                    if line.startswith('model name'))
    except (OSError, StopIteration):
        pass
    return f'{name}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}'


def bench(data: str | None) -> int:
    from exact.workbench import diagnose, fit_model, load_dataset

    tmp = None
    if data is None or not Path(data).exists() or not any(Path(data).iterdir()):
        from exact.sim.generate import generate

        out = Path(data) if data else Path(tempfile.mkdtemp(prefix='bench_workbench_'))
        tmp = None if data else out
        t0 = time.perf_counter()
        for task in ('reach', 'dig_dump', 'dig_dump_return'):
            generate(task, out=out / task, render=False, progress=False, seed=2026)
        print(f'generated the Table I data (realistic plant) into {out} in {time.perf_counter() - t0:.1f} s')
        data = str(out)
    from exact.data import bagio, schema
    from exact.workbench.data import LoadOptions
    from exact.workbench.scenarios import OIL_SIGNAL

    bags = sorted(p for p in Path(data).rglob('metadata.yaml'))
    oil = all(schema.OIL_TEMPERATURE in bagio.bag_topics(p.parent) for p in bags)  # generated since issue 14
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        ds = load_dataset([p.parent for p in bags], LoadOptions(signals=(OIL_SIGNAL,) if oil else ()))
    t_load = time.perf_counter() - t0
    s = ds.summary()
    print(f'loaded {s["bags"]} bags, {ds.samples()} samples ({s["fit"]["samples"]} fit, {s["heldout"]["samples"]} '
          f'held out), signals {list(ds.signals)}, in {t_load:.2f} s')
    t0, c0 = time.perf_counter(), time.process_time()
    fitted = fit_model('linear', ds)
    t_fit = time.perf_counter() - t0
    t0 = time.perf_counter()
    diag = diagnose(ds, fitted.model)
    t_diag = time.perf_counter() - t0
    c_all = time.process_time() - c0  # CPU time: what a shared machine's load does not inflate
    n_cand = len({c.effect for jd in diag.joints for c in jd.candidates})
    print(diag.format())
    print()
    print(f'fit (linear): {t_fit:.2f} s; diagnose with {n_cand} candidate effects x 4 joints and signals '
          f'{list(ds.signals)}: {t_diag:.2f} s; '
          f'fit + diagnose: {t_fit + t_diag:.2f} s (aim < 10 s; CPU time {c_all:.2f} s) on {cpu()}')
    if tmp is not None:
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
    return 0


def must_show(draws: int, seed0: int, effects: list[str]) -> int:
    from exact.hydraulics import PAPER_COEFFS
    from exact.workbench import diagnose, fit_model, load_dataset
    from exact.workbench.scenarios import record, run_draw, run_rounds

    warnings.simplefilter('ignore')
    t_all = time.perf_counter()
    summary = []
    for effect in effects:
        results = []
        for k in range(draws):
            r = run_draw(effect, seed0 + k)
            results.append(r)
            print(r.line(), flush=True)
        first = sum(r.ranked_first for r in results)
        cut = sum(r.cut for r in results)
        acc = sum(r.accurate for r in results)
        ok = sum(r.passed for r in results)
        factors = np.array([r.factor for r in results])
        all_min = min(r.factor_all for r in results)
        line = (f'{effect:<13s} ranked first {first}/{draws}, cut >= 5x {cut}/{draws} (median '
                f'{np.median(factors):.1f}x, min {factors.min():.1f}x; all affected joints min {all_min:.1f}x), '
                f'parameter within 10% {acc}/{draws}, all three {ok}/{draws}')
        summary.append(line)
        print('==', line, flush=True)
    print()
    pairs = [(['delay@boom(delay_s=0.3)', 'dead_zone@boom(width=0.15)'], 7),
             (['dead_zone@stick(width=0.12)', 'saturation@stick(max_speed=0.12)'], 8),
             (['asymmetry@bucket(gain_pos=1.2,gain_neg=0.8)', 'delay@bucket(delay_s=0.2)'], 9)]
    for terms, seed in pairs:
        found, diags, errors = run_rounds(terms, seed)
        want = {t.split('(')[0] for t in terms}
        ok = set(found[:2]) == want and diags[-1].nothing_missing
        j = terms[0].split('@')[1].split('(')[0]
        errs = ' -> '.join(f'{e[["swing", "boom", "stick", "bucket"].index(j)]:.4f}' for e in errors)
        line = (f'two hidden {" + ".join(terms)}: rounds found {found}, {j} free-run RMSE {errs} rad, then nothing '
                f'missing: {diags[-1].nothing_missing} -> {"PASS" if ok else "FAIL"}')
        summary.append(line)
        print(line, flush=True)
    a_ref = np.array([PAPER_COEFFS[j] for j in PAPER_COEFFS])
    nothing, worst = 0, 0.0
    for k in range(5):
        with tempfile.TemporaryDirectory() as d:
            record('paper_linear', 100 + k, d)
            ds = load_dataset(d)
            dg = diagnose(ds, 'linear')
            f = fit_model('linear', ds)
            ab = np.array([[f.model.params()[f'base.{j}.{p}'] for p in 'ab'] for j in PAPER_COEFFS])
            worst = max(worst, float(np.max(np.abs(ab / a_ref - 1))))
            nothing += dg.nothing_missing
    line = f'paper_linear (nothing hidden): nothing missing {nothing}/5, Eq. 1 recovered within {100 * worst:.2f} %'
    summary.append(line)
    print(line)
    print('\nsummary:')
    for line in summary:
        print('  ' + line)
    print(f'must-show total {time.perf_counter() - t_all:.0f} s on {cpu()}')
    return 0


def main(argv: list[str] | None = None) -> int:
    from exact.workbench.scenarios import EFFECTS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--data', help='folder with (or for) the Table I bags; default: generated into a temp folder')
    p.add_argument('--must-show', action='store_true', help='hidden-effect rates instead of the benchmark')
    p.add_argument('--draws', type=int, default=10, help='random draws per effect (default 10)')
    p.add_argument('--seed', type=int, default=1000, help='first draw seed (default 1000)')
    p.add_argument('--effects', default=','.join(EFFECTS), help=f'comma-separated (default: {",".join(EFFECTS)})')
    args = p.parse_args(argv)
    if args.must_show:
        return must_show(args.draws, args.seed, args.effects.split(','))
    return bench(args.data)


if __name__ == '__main__':
    sys.exit(main())
