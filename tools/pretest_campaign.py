"""Does the pretest predict the machine? For each stand-in machine and excitation length: record the excitation
(``exact model excite``), run ``exact pretest`` with ``--truth`` (the machine itself as a validation row) and collect
the predicted against the real closed-loop success, the Eq. 1 pretest and the open-loop protocol, and the times.

    nice -n 19 tools/run.sh python tools/pretest_campaign.py --policy runs/ship/export --data runs/ship/data \\
        --machines worn new cold heavy_bucket leaky_boom --seconds 30 120 --episodes 20 --threads 1 -o runs/pretest

Writes OUT/campaign.json and OUT/campaign.md (one table row per machine and excitation length); every pretest's
own pretest.json / report.html under OUT/<machine>_<seconds>s/.

    tools/run.sh python tools/pretest_campaign.py --collect ship=runs/campaign_ship_A ship=runs/campaign_ship_B \
        robust=runs/campaign_robust -o docs/pretest/reach

collects campaigns (VARIANT=DIR) into one table: a row per machine x variant x decoding (as trained / decoded for
the fitted model), the machine's success against the fitted-model pretest, the Eq. 1 pretest and the open-loop
protocol, the gap in points and the rank correlation (Spearman) over the rows.

    tools/run.sh python tools/pretest_campaign.py --collect-chunks dd48=docs/pretest/runs/campaign11_dd48 \
        -o docs/pretest/dig_dump

collects the same table from chunk folders run by hand, each named ``VARIANT[_eq1]_{machine|pretest}_MACHINE_SEED``
(``exact eval --plant`` -> eval_metrics.json, ``exact pretest`` -> pretest.json; VARIANT ``decoded`` is the policy
decoded for the fitted model, ``final`` / ``astrained`` the policy as trained, ``single-decoded`` (any
``NAME-decoded``) the variant NAME decoded for the fitted model), a start counted once per row, with
how many of the starts run on both sides agree.
"""

from __future__ import annotations

import argparse
import json
import math
from collections import defaultdict
from pathlib import Path

from exact.policy.pretest.pretest import PretestConfig, pretest
from exact.workbench import ExcitationConfig, excite

EPISODE_S = 30.0  # one excitation bag [s] (exact model excite's default 300 steps)


#: Rows ``--reuse`` takes from an earlier campaign: they depend on the policy, the starts and the machine only
#: (the machine as trained; Eq. 1 fitted to the same excitation), not on the fitted model.
REUSABLE = ('machine', 'eq1')


def reused(folders: list[str], machine: str, seconds: float, episodes: int) -> dict:
    """The ``REUSABLE`` rows of ``machine`` at ``seconds`` with ``episodes`` starts from earlier campaigns."""
    found = {}
    for folder in folders:
        for r in json.loads((Path(folder) / 'campaign.json').read_text()):
            if r['machine'] == machine and abs(r['excitation_s'] - seconds) < 1e-6:
                found.update({f'{n}_success': r[f'{n}_success'] for n in REUSABLE
                              if r.get(f'{n}_success') and r[f'{n}_success'][1] == episodes})
    return found


def run_one(args: argparse.Namespace, machine: str, seconds: float) -> dict:
    """Excite ``machine`` for ``seconds`` and pretest the policy against it -> the row of the table."""
    out = Path(args.out) / f'{machine}_{seconds:g}s'
    episodes = max(1, math.ceil(seconds / EPISODE_S))
    steps = int(round(seconds / episodes / 0.1))
    excite(machine, out / 'bags', ExcitationConfig(episodes=episodes, steps=steps, seed=args.seed), overwrite=True)
    old = reused(args.reuse, machine, seconds, args.episodes) if args.reuse else {}
    cfg = PretestConfig(model=args.model, episodes=args.episodes, seed_base=args.seed_base, adapt=not args.no_adapt,
                        truth=None if args.no_truth else machine, eq1=not args.no_eq1, threads=args.threads,
                        threshold=args.threshold, max_steps=args.max_steps,
                        skip_rows=tuple(n for n in REUSABLE if f'{n}_success' in old), execution=args.execution)
    r = pretest(args.policy, [out / 'bags'], out, cfg, data=args.data, progress=True)
    rows = r['closed_loop']
    return {'machine': machine, 'excitation_s': r['excitation_s'], **old,
            'reused_from': list(args.reuse) if old else [],
            **{f'{name}_success': [rows[name]['successes'], rows[name]['episodes']] for name in rows},
            'decision': r['verdict']['decision'],
            'open_loop_passes': {k: v['passes'] for k, v in r['open_loop'].items()},
            'steps_s': r['steps_s'], 'report': r['files'].get('report')}


def markdown(rows: list[dict]) -> str:
    names = ['machine', 'machine_adapted', 'fitted', 'fitted_adapted', 'eq1']
    head = '| machine | excitation [s] | ' + ' | '.join(names) + ' | decision | open loop (Eq. 1 / fitted) | ' \
           'fit [s] | total [s] |'
    lines = [head, '|' + '---|' * (len(names) + 6)]
    for r in rows:
        cells = [f'{r[n + "_success"][0]}/{r[n + "_success"][1]}' if n + '_success' in r else '-' for n in names]
        ol = r['open_loop_passes']
        keys = ('targets',) if 'targets' in ol else ('paper_eq1', 'fitted')  # a joint policy: no valve model
        ol_text = ' / '.join('pass' if ol.get(k) else 'fail' for k in keys) if ol else '-'
        lines.append(f'| {r["machine"]} | {r["excitation_s"]:.0f} | ' + ' | '.join(cells) +
                     f' | {r["decision"]} | {ol_text} | {r["steps_s"]["fit"]:.0f} | {sum(r["steps_s"].values()):.0f} |')
    return '\n'.join(lines) + '\n'


def _rate(pair) -> float:
    return pair[0] / pair[1] if pair and pair[1] else float('nan')


def collect(specs: list[str]) -> list[dict]:
    """VARIANT=DIR campaigns -> one row per machine x variant x decoding, with the predictions and the gaps."""
    rows = []
    for spec in specs:
        variant, _, folder = spec.partition('=')
        if not folder:
            raise SystemExit(f'--collect: expected VARIANT=DIR, got {spec!r}')
        for r in json.loads((Path(folder) / 'campaign.json').read_text()):
            ol = r.get('open_loop_passes') or {}
            for decoding, truth, fitted, eq1 in (('as trained', 'machine', 'fitted', 'eq1'),
                                                 ('decoded', 'machine_adapted', 'fitted_adapted', None)):
                if f'{truth}_success' not in r:
                    continue
                rows.append({'machine': r['machine'], 'variant': variant, 'decoding': decoding,
                             'excitation_s': r['excitation_s'], 'truth': r[f'{truth}_success'],
                             'fitted': r.get(f'{fitted}_success'), 'eq1': r.get(f'{eq1}_success') if eq1 else None,
                             'open_loop': ol.get('fitted') if decoding == 'as trained' else None,
                             'decision': r['decision'] if decoding == 'as trained' else None})
    return rows


#: Chunk variants that are the policy itself: as trained, or (``decoded``) decoded for the fitted model.
AS_ITSELF = ('final', 'astrained', 'decoded')


def _chunk(folder: Path) -> tuple[str, str, str, str]:
    """``VARIANT[-decoded][_eq1]_{machine|pretest}_MACHINE_SEED`` -> (variant, kind, machine, decoding of the machine
    run: 'decoded' for ``decoded`` or ``VARIANT-decoded``, else 'as trained')."""
    parts = [p for p in folder.name.split('_') if p != 'eq1']
    if len(parts) < 4 or parts[1] not in ('machine', 'pretest') or not parts[-1].isdigit():
        raise SystemExit(f'--collect-chunks: {folder}: expected '
                         'VARIANT[-decoded][_eq1]_{machine|pretest}_MACHINE_SEED')
    variant, dash, suffix = parts[0].partition('-')
    if dash and suffix != 'decoded' or not variant:
        raise SystemExit(f'--collect-chunks: {folder}: variant {parts[0]!r}: expected VARIANT or VARIANT-decoded')
    decoding = 'decoded' if dash or variant == 'decoded' else 'as trained'
    return ('final' if variant in AS_ITSELF else variant), parts[1], '_'.join(parts[2:-1]), decoding


def _read_chunk(folder: Path, policy: str, runs: dict, open_loop: dict) -> None:
    """One chunk folder's episodes into ``runs[(policy, variant, decoding, machine, source)] = {seed: success}``."""
    variant, kind, machine, decoding = _chunk(folder)
    name = 'eval_metrics.json' if kind == 'machine' else 'pretest.json'
    try:
        r = json.loads((folder / name).read_text())
    except (OSError, ValueError) as e:
        raise SystemExit(f'--collect-chunks: {folder / name}: {e}') from e
    if kind == 'machine':
        episodes = {'truth': r['closed_loop']['rows']['act']['episodes_detail']}
        keys = {(decoding, 'truth'): 'truth'}
    else:
        episodes = {k: v['episodes_detail'] for k, v in r['closed_loop'].items()}
        keys = {('decoded' if k.endswith('_adapted') else 'as trained', k.removesuffix('_adapted')): k
                for k in episodes if k.removesuffix('_adapted') in ('fitted', 'eq1')}
        if r.get('open_loop', {}).get('fitted'):
            open_loop[(policy, variant, machine)] = r['open_loop']['fitted']['passes']
    for (decoding, source), key in keys.items():
        runs[(policy, variant, decoding, machine, source)].update(
            {e['seed']: bool(e['success']) for e in episodes[key]})


def collect_chunks(specs: list[str]) -> list[dict]:
    """POLICY=DIR folders of chunks -> the rows of ``collect`` (one per policy x variant x decoding x machine run
    on the machine), each start counted once, with ``agree``: the starts run on both sides that agree."""
    runs, open_loop = defaultdict(dict), {}
    for spec in specs:
        policy, _, folder = spec.partition('=')
        if not folder:
            raise SystemExit(f'--collect-chunks: expected POLICY=DIR, got {spec!r}')
        for d in sorted(p for p in Path(folder).iterdir() if p.is_dir()):
            _read_chunk(d, policy, runs, open_loop)

    def count(key):
        got = runs.get(key)
        return [sum(got.values()), len(got)] if got else None

    rows = []
    for key in sorted(k for k in runs if k[4] == 'truth'):
        policy, variant, decoding, machine, _ = key
        truth, fitted = runs[key], runs.get(key[:4] + ('fitted',), {})
        both = sorted(set(truth) & set(fitted))
        rows.append({'machine': machine, 'variant': f'{policy} {variant}', 'decoding': decoding,
                     'truth': count(key), 'fitted': count(key[:4] + ('fitted',)),
                     'eq1': count(key[:4] + ('eq1',)), 'decision': None,
                     'open_loop': open_loop.get((policy, variant, machine)) if decoding == 'as trained' else None,
                     'agree': [sum(truth[s] == fitted[s] for s in both), len(both)]})
    return rows


def collect_markdown(rows: list[dict]) -> str:
    from scipy.stats import spearmanr

    def cell(pair):
        return '-' if not pair else f'{pair[0]}/{pair[1]} ({100 * _rate(pair):.0f} %)'

    lines = ['| machine | policy | decoding | the machine | pretest, fitted model | gap [points] | pretest, Eq. 1 | '
             'gap [points] | open loop (fitted) |', '|' + '---|' * 9]
    paired = any('agree' in r for r in rows)
    if paired:
        lines[0] += ' starts that agree (fitted) |'
        lines[1] += '---|'
    for r in rows:
        gaps = [f'{100 * (_rate(r[k]) - _rate(r["truth"])):+.0f}' if r[k] else '-' for k in ('fitted', 'eq1')]
        ol = '-' if r['open_loop'] is None else ('pass' if r['open_loop'] else 'fail')
        agree = r.get('agree') or [0, 0]
        lines.append(f'| {r["machine"]} | {r["variant"]} | {r["decoding"]} | {cell(r["truth"])} | '
                     f'{cell(r["fitted"])} | {gaps[0]} | {cell(r["eq1"])} | {gaps[1]} | {ol} |'
                     + (f' {agree[0]}/{agree[1]} |' if paired and agree[1] else ' - |' if paired else ''))
    out = ['\n'.join(lines), '']
    for name in ('fitted', 'eq1'):
        have = [r for r in rows if r[name]]
        truth, pred = [_rate(r['truth']) for r in have], [_rate(r[name]) for r in have]
        gap = max((abs(a - b) for a, b in zip(truth, pred)), default=float('nan'))
        constant = len(set(pred)) < 2 or len(set(truth)) < 2
        rho = spearmanr(truth, pred).statistic if len(have) > 2 and not constant else float('nan')
        rank = (f'Spearman rank correlation {rho:.2f}' if math.isfinite(rho) else
                'rank correlation undefined (the same value in every row)' if constant else 'rank correlation -')
        within = sum(abs(a - b) <= 0.10 + 1e-9 for a, b in zip(truth, pred))
        out.append(f'- pretest on the {"fitted model" if name == "fitted" else "Eq. 1 fit"}: {len(have)} rows, '
                   f'{within} within 10 points of the machine, largest gap {100 * gap:.0f} points, {rank}')
    return '\n'.join(out) + '\n'


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--collect', nargs='+', metavar='VARIANT=DIR', help='collect campaigns into one table (-o: '
                   'OUT.md and OUT.json) instead of running one')
    p.add_argument('--collect-chunks', nargs='+', metavar='POLICY=DIR', help='collect chunk folders run by hand '
                   '(VARIANT[_eq1]_{machine|pretest}_MACHINE_SEED) into one table, as --collect')
    p.add_argument('--policy', nargs='+')
    p.add_argument('--data', nargs='+', help="the policy's demonstrations (adds the open-loop protocol)")
    p.add_argument('--machines', nargs='+', default=['worn', 'new', 'cold', 'heavy_bucket', 'leaky_boom'])
    p.add_argument('--seconds', nargs='+', type=float, default=[120.0], help='excitation lengths [s]')
    p.add_argument('--episodes', type=int, default=20)
    p.add_argument('--seed-base', type=int, default=1_000_000)
    p.add_argument('--seed', type=int, default=0, help='excitation seed')
    p.add_argument('--model', default='auto')
    p.add_argument('--threshold', type=float, default=0.7)
    p.add_argument('--threads', type=int, default=1)
    p.add_argument('--max-steps', type=int, help="closed-loop step limit (default: the task's)")
    p.add_argument('--execution', metavar='SPEC', help="the policy's execution in every row (e.g. ensemble:m=0.01, "
                   "the dig tasks' recipe; default: the checkpoint's)")
    p.add_argument('--no-truth', action='store_true', help='predictions only (the machine rows of another '
                   'excitation length are the same: same policy, starts and machine)')
    p.add_argument('--no-eq1', action='store_true', help='skip the Eq. 1 row')
    p.add_argument('--no-adapt', action='store_true', help='skip the rows decoded for the fitted model')
    p.add_argument('--reuse', nargs='+', default=[], metavar='DIR', help='earlier campaigns of the same policy and '
                   'starts: their machine (as trained) and Eq. 1 rows are taken, not run again')
    p.add_argument('-o', '--out', default='runs/pretest_campaign')
    args = p.parse_args()
    if args.collect or args.collect_chunks:
        rows = collect(args.collect) if args.collect else collect_chunks(args.collect_chunks)
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out + '.json').write_text(json.dumps(rows, indent=1) + '\n')
        Path(args.out + '.md').write_text(collect_markdown(rows))
        print(collect_markdown(rows))
        return
    if not args.policy:
        p.error('--policy is required (unless --collect)')
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for machine in args.machines:
        for seconds in args.seconds:
            rows.append(run_one(args, machine, seconds))
            (out / 'campaign.json').write_text(json.dumps(rows, indent=2) + '\n')
            (out / 'campaign.md').write_text(markdown(rows))
            print(markdown(rows[-1:]).splitlines()[-1], flush=True)
    print(markdown(rows))


if __name__ == '__main__':
    main()
