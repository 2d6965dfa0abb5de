"""Pair the machine's closed loop with the pretest's prediction, start by start.

A campaign run in chunks (``exact eval --plant MACHINE --episodes 10 --seed-base S`` on the machine and
``exact pretest --episodes 10 --seed-base S`` on its bags, for several S) leaves one output folder per chunk. This
joins them by start seed into one row per group:

    tools/run.sh python tools/pair_runs.py --row worn runs/c8/machine_worn_* -- runs/c8/pretest_worn_* \\
        --row cold runs/c8/machine_cold_* -- runs/c8/pretest_cold_* -o docs/pretest/runs/campaign8

Per row: the machine's successes and the prediction's over the starts both ran (95 % Wilson intervals), the gap
in points, how many starts agree (both succeed or both fail), the final tip error of both and the dumped soil with
their paired differences, the mean episode length and the mean steps until the task was done (``done_step``, over
the starts both sides succeeded on; outputs recorded before it show the length alone), and the episodes near a
tolerance (``exact.operators.criteria.margin``, from each episode's final tip error and dumped volume, so older
outputs without margins count too). A row whose machine runs were decoded for a fitted model (``exact eval
--machine-model``) is paired with the predictions decoded the same way (``exact pretest --adapt``: their
'fitted_adapted' row). A start run twice in a group is an error (naming both folders), and so is a start one side
lacks: nothing is silently left out. Writes OUT/pairs.json and OUT/pairs.md; prints the table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from exact.operators.criteria import margin
from exact.policy.eval.metrics import wilson_interval

#: The result file of each kind of output folder and where its episodes are; a machine run decoded for a fitted
#: model (``exact eval --machine-model``) pairs with the prediction decoded the same way (``exact pretest --adapt``)
SOURCES = {'eval_metrics.json': ('closed_loop', 'rows', 'act'), 'pretest.json': ('closed_loop', 'fitted')}
ADAPTED = ('closed_loop', 'fitted_adapted')


class PairError(ValueError):
    """Folders that cannot be paired (named in the message)."""


def episodes(folder: Path, decoded: bool = False) -> dict[int, dict[str, Any]]:
    """The closed-loop episodes of one ``exact eval`` (row 'act') or ``exact pretest`` (row 'fitted', or
    'fitted_adapted' when ``decoded``) folder, by start seed."""
    for name, keys in SOURCES.items():
        path = folder / name
        if path.is_file():
            data = json.loads(path.read_text())
            keys = ADAPTED if decoded and name == 'pretest.json' else keys
            try:
                task = data['task']
                for k in keys:
                    data = data[k]
                out = {}
                for e in data['episodes_detail']:
                    tip = math.nan if e['tip_error_m'] is None else float(e['tip_error_m'])  # dig_dump: none (null)
                    out[int(e['seed'])] = {**e, 'folder': str(folder), 'tip_error_m': tip,
                                           'margin': margin(task, tip, e['dumped_m3'])}
                return out
            except (KeyError, TypeError) as exc:
                hint = ' (the machine ran decoded for a fitted model: run exact pretest --adapt)' if decoded else ''
                raise PairError(f'{path}: no closed-loop episodes at {"/".join(keys)} ({exc}){hint}') from exc
    raise PairError(f'{folder}: neither {" nor ".join(SOURCES)} (not an exact eval or exact pretest output)')


def machine_decoded(folders: list[Path]) -> bool:
    """Whether the machine's runs were decoded for a fitted model (``machine_decoding`` in eval_metrics.json); the
    folders of one row must agree."""
    flags = {}
    for folder in folders:
        path = folder / 'eval_metrics.json'
        if path.is_file():
            flags[folder] = bool(json.loads(path.read_text()).get('machine_decoding'))
    if len(set(flags.values())) > 1:
        raise PairError('machine runs decoded for a fitted model and as trained in one row: decoded '
                        f'{_few([str(f) for f, d in flags.items() if d])}, as trained '
                        f'{_few([str(f) for f, d in flags.items() if not d])}')
    return any(flags.values())


def gather(folders: list[Path], decoded: bool = False) -> dict[int, dict[str, Any]]:
    """The episodes of several folders by seed; a seed in two of them is an error."""
    out: dict[int, dict[str, Any]] = {}
    for folder in folders:
        for seed, ep in episodes(folder, decoded).items():
            if seed in out:
                raise PairError(f'start {seed} is in both {out[seed]["folder"]} and {folder}')
            out[seed] = ep
    return out


def _mean(values: list[float]) -> float:
    vals = [v for v in values if v is not None and not math.isnan(v)]
    return sum(vals) / len(vals) if vals else math.nan


def _sd(values: list[float]) -> float:
    m = _mean(values)
    vals = [v for v in values if not math.isnan(v)]
    return math.sqrt(sum((v - m) ** 2 for v in vals) / (len(vals) - 1)) if len(vals) > 1 else math.nan


def _few(seeds: list[Any]) -> str:
    return str(seeds[:5])[:-1] + (', ...]' if len(seeds) > 5 else ']')


def pair_row(name: str, machine: list[Path], predicted: list[Path], band: float = 0.1) -> dict[str, Any]:
    """One row: the machine's episodes against the prediction's, start by start (decoded for the fitted model on
    both sides when the machine's runs were)."""
    decoded = machine_decoded(machine)
    m, p = gather(machine), gather(predicted, decoded)
    if set(m) != set(p):
        only_m, only_p = sorted(set(m) - set(p)), sorted(set(p) - set(m))
        raise PairError(f'{name}: starts not on both sides (machine only: {_few(only_m)}; prediction only: '
                        f'{_few(only_p)})')
    seeds = sorted(m)
    n = len(seeds)

    def side(eps: dict[int, dict[str, Any]]) -> dict[str, Any]:
        ok = sum(bool(eps[s]['success']) for s in seeds)
        near = [s for s in seeds if abs(eps[s]['margin']) < band]
        return {'successes': ok, 'success_ci95': list(wilson_interval(ok, n)),
                'tip_error_mean_m': _mean([eps[s]['tip_error_m'] for s in seeds]),
                'dumped_mean_m3': _mean([eps[s]['dumped_m3'] for s in seeds]),
                'mean_steps': _mean([eps[s]['steps'] for s in seeds]),
                'mean_done_step': _mean([eps[s]['done_step'] for s in done]), 'near_tolerance': len(near)}

    # steps to the task done: over the starts both sides succeeded on (and recorded it), the same starts each side
    done = [s for s in seeds if m[s].get('done_step') is not None and p[s].get('done_step') is not None]

    diff = [p[s]['tip_error_m'] - m[s]['tip_error_m'] for s in seeds]
    dumped = [p[s]['dumped_m3'] - m[s]['dumped_m3'] for s in seeds]
    row = {'row': name, 'starts': n, 'seeds': [seeds[0], seeds[-1]] if seeds else [], 'decoded': decoded,
           'machine': side(m),
           'predicted': side(p), 'agree': sum(bool(m[s]['success']) == bool(p[s]['success']) for s in seeds),
           'tip_error_diff_mean_m': _mean(diff), 'tip_error_diff_sd_m': _sd(diff),
           'dumped_diff_mean_m3': _mean(dumped), 'dumped_diff_sd_m3': _sd(dumped), 'band': band,
           'done_starts': len(done)}
    row['gap_points'] = 100.0 * (row['predicted']['successes'] - row['machine']['successes']) / n if n else math.nan
    return row


def markdown(rows: list[dict[str, Any]]) -> str:
    """The rows as a markdown table."""
    head = ('| row | starts | the machine | predicted | gap [points] | starts agreeing | final tip error [m] machine / '
            'predicted (paired difference, sd) | dumped [m^3] machine / predicted (paired difference, sd) | mean steps '
            '(to the task done) machine / predicted | near a tolerance machine / predicted |')
    lines = [head, '|' + '---|' * 10]
    for r in rows:
        m, p = r['machine'], r['predicted']
        lines.append(f'| {r["row"]} | {r["starts"]} | {m["successes"]}/{r["starts"]} | {p["successes"]}/{r["starts"]} '
                     f'| {r["gap_points"]:+.0f} | {r["agree"]}/{r["starts"]} | {_paired(r, "tip_error", "m")} '
                     f'| {_paired(r, "dumped", "m3")} | {_steps(m)} / {_steps(p)} | {m["near_tolerance"]} / '
                     f'{p["near_tolerance"]} |')
    return '\n'.join(lines) + '\n'


def _paired(row: dict[str, Any], what: str, unit: str) -> str:
    """'0.164 / 0.170 (+0.006, 0.010)': both sides' means and the paired difference; '-' where the task has none
    (dig_dump's tip error)."""
    m, p = row['machine'][f'{what}_mean_{unit}'], row['predicted'][f'{what}_mean_{unit}']
    if math.isnan(m) or math.isnan(p):
        return '-'
    return (f'{m:.3f} / {p:.3f} ({row[f"{what}_diff_mean_{unit}"]:+.3f}, '
            f'{_fmt_sd(row[f"{what}_diff_sd_{unit}"])})')


def _fmt_sd(value: float) -> str:
    return '-' if math.isnan(value) else f'{value:.3f}'


def _steps(side: dict[str, Any]) -> str:
    """'571 (420)': mean steps and, where the episodes record it, the mean steps until the task was done."""
    done = side.get('mean_done_step')
    return f'{side["mean_steps"]:.0f}' + ('' if done is None or math.isnan(done) else f' ({done:.0f})')


def parse_rows(argv: list[str]) -> list[tuple[str, list[Path], list[Path]]]:
    """``--row NAME MACHINE_DIR... -- PREDICTED_DIR...`` groups (argparse cannot split them at ``--``)."""
    rows, i = [], 0
    while i < len(argv):
        if argv[i] != '--row' or i + 1 >= len(argv):
            raise PairError(f'expected --row NAME MACHINE_DIR... -- PREDICTED_DIR..., got {argv[i:i + 3]}')
        name, j = argv[i + 1], i + 2
        k = argv.index('--', j) if '--' in argv[j:] else -1
        if k < 0:
            raise PairError(f'--row {name}: no "--" between the machine\'s folders and the prediction\'s')
        end = next((x for x in range(k + 1, len(argv)) if argv[x] == '--row'), len(argv))
        machine, predicted = [Path(a) for a in argv[j:k]], [Path(a) for a in argv[k + 1:end]]
        if not machine or not predicted:
            raise PairError(f'--row {name}: needs folders on both sides of "--"')
        rows.append((name, machine, predicted))
        i = end
    return rows


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('-o', '--out', type=Path, help='folder for pairs.json and pairs.md (default: print only)')
    parser.add_argument('--band', type=float, default=0.1, help='near a tolerance: |margin| below this (default 0.1)')
    out_args = [a for a in argv if a in ('-h', '--help')]
    for flag in ('-o', '--out', '--band'):
        if flag in argv:
            i = argv.index(flag)
            out_args += argv[i:i + 2]
            argv = argv[:i] + argv[i + 2:]
    opts = parser.parse_args(out_args)
    try:
        rows = [pair_row(name, m, p, opts.band) for name, m, p in parse_rows(argv)]
    except PairError as exc:
        print(f'pair_runs: {exc}', file=sys.stderr)
        return 1
    text = markdown(rows)
    print(text, end='')
    if opts.out:
        opts.out.mkdir(parents=True, exist_ok=True)
        (opts.out / 'pairs.json').write_text(json.dumps(rows, indent=2) + '\n')
        (opts.out / 'pairs.md').write_text(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
