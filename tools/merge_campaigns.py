#!/usr/bin/env python3
"""One campaign.json whose rows sum chunks of starts run as separate campaigns (same policy, machine, excitation).

    tools/merge_campaigns.py OUT machine,fitted,eq1 A/campaign.json B/campaign.json   # -> OUT/campaign.json

Each row's ``KEY_success`` pairs [successes, episodes] are summed per (machine, excitation); the open-loop passes are
the first chunk's (the same policy and demonstrations); ``merged_from`` names the chunks. The result is read by
``tools/pretest_campaign.py --collect`` like any campaign (docs/pretest.md, campaign 16).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def merge(paths: list[Path], keys: list[str]) -> list[dict]:
    rows: dict[tuple, dict] = {}
    for path in paths:
        try:
            chunk = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise SystemExit(f'merge_campaigns: {path}: {exc}') from exc
        for r in chunk:
            key = (r['machine'], r['excitation_s'])
            m = rows.setdefault(key, {'machine': r['machine'], 'excitation_s': r['excitation_s'], 'merged_from': [],
                                      'decision': [], 'open_loop_passes': {}, 'steps_s': r['steps_s']})
            m['merged_from'].append(str(path))
            m['decision'].append(r['decision'])
            m['open_loop_passes'] = m['open_loop_passes'] or r.get('open_loop_passes') or {}
            for k in keys:
                if r.get(f'{k}_success'):
                    total = m.setdefault(f'{k}_success', [0, 0])
                    total[0] += r[f'{k}_success'][0]
                    total[1] += r[f'{k}_success'][1]
    for m in rows.values():
        m['decision'] = ' / '.join(m['decision'])
    return list(rows.values())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('out', type=Path, help='folder of the merged campaign.json')
    p.add_argument('keys', help='rows to sum, comma-separated (machine, fitted, eq1, machine_adapted, ...)')
    p.add_argument('campaigns', nargs='+', type=Path, help='the chunks: campaign.json files')
    args = p.parse_args()
    rows = merge(args.campaigns, args.keys.split(','))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'campaign.json').write_text(json.dumps(rows, indent=1))
    for r in rows:
        print(r['machine'], {k: r.get(f'{k}_success') for k in args.keys.split(',')})


if __name__ == '__main__':
    main()
