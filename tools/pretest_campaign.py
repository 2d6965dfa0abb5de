"""Does the pretest predict the machine? For each stand-in machine and excitation length: record the excitation
(``exact model excite``), run ``exact pretest`` with ``--truth`` (the machine itself as a validation row) and collect
the predicted against the real closed-loop success, the Eq. 1 pretest and the open-loop protocol, and the times.

    nice -n 19 tools/run.sh python tools/pretest_campaign.py --policy runs/ship/export --data runs/ship/data \\
        --machines worn new cold heavy_bucket leaky_boom --seconds 30 120 --episodes 20 --threads 1 -o runs/pretest

Writes OUT/campaign.json and OUT/campaign.md (one table row per machine and excitation length); every pretest's
own pretest.json / report.html under OUT/<machine>_<seconds>s/.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from exact.policy.pretest.pretest import PretestConfig, pretest
from exact.workbench import ExcitationConfig, excite

EPISODE_S = 30.0  # one excitation bag [s] (exact model excite's default 300 steps)


def run_one(args: argparse.Namespace, machine: str, seconds: float) -> dict:
    """Excite ``machine`` for ``seconds`` and pretest the policy against it -> the row of the table."""
    out = Path(args.out) / f'{machine}_{seconds:g}s'
    episodes = max(1, math.ceil(seconds / EPISODE_S))
    steps = int(round(seconds / episodes / 0.1))
    excite(machine, out / 'bags', ExcitationConfig(episodes=episodes, steps=steps, seed=args.seed), overwrite=True)
    cfg = PretestConfig(model=args.model, episodes=args.episodes, seed_base=args.seed_base, adapt=True,
                        truth=machine, threads=args.threads, threshold=args.threshold, max_steps=args.max_steps)
    r = pretest(args.policy, [out / 'bags'], out, cfg, data=args.data, progress=True)
    rows = r['closed_loop']
    return {'machine': machine, 'excitation_s': r['excitation_s'],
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
        ol_text = ' / '.join('pass' if ol.get(k) else 'fail' for k in ('paper_eq1', 'fitted')) if ol else '-'
        lines.append(f'| {r["machine"]} | {r["excitation_s"]:.0f} | ' + ' | '.join(cells) +
                     f' | {r["decision"]} | {ol_text} | {r["steps_s"]["fit"]:.0f} | {sum(r["steps_s"].values()):.0f} |')
    return '\n'.join(lines) + '\n'


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--policy', required=True, nargs='+')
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
    p.add_argument('-o', '--out', default='runs/pretest_campaign')
    args = p.parse_args()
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
