"""merge.py OUT KEYS IN...: one campaign.json whose rows sum the given campaign.json rows per machine (chunks of starts)."""
import json, sys
from pathlib import Path
out, keys, ins = Path(sys.argv[1]), sys.argv[2].split(','), sys.argv[3:]
rows = {}
for p in ins:
    for r in json.loads(Path(p).read_text()):
        m = rows.setdefault((r['machine'], r['excitation_s']), {'machine': r['machine'], 'excitation_s': r['excitation_s'],
                            'merged_from': [], 'decision': [], 'open_loop_passes': {}, 'steps_s': r['steps_s']})
        m['merged_from'].append(p); m['decision'].append(r['decision'])
        m['open_loop_passes'] = m['open_loop_passes'] or r.get('open_loop_passes') or {}  # the same policy and data
        for k in keys:
            if r.get(f'{k}_success'):
                a = m.setdefault(f'{k}_success', [0, 0]); a[0] += r[f'{k}_success'][0]; a[1] += r[f'{k}_success'][1]
for m in rows.values():
    m['decision'] = ' / '.join(m['decision'])
out.mkdir(parents=True, exist_ok=True)
(out / 'campaign.json').write_text(json.dumps(list(rows.values()), indent=1))
print(out, [(m['machine'], {k: m.get(f'{k}_success') for k in keys}) for m in rows.values()])
