"""The self-contained HTML page of ``exact pretest``: the verdict, every row's predicted success with its 95 %
interval and failure modes, the fitted model against Eq. 1, the paper's open-loop protocol, the timings and the
closed-loop bucket-tip paths (the eval report's figure and table helpers; images embedded as base64 PNG)."""

from __future__ import annotations

import html
import tempfile
from pathlib import Path
from typing import Any

from exact.constants import JOINT_NAMES
from exact.policy.eval import report as eval_report
from exact.policy.eval.report import _fmt, _img, _table_html
from exact.policy.pretest.pretest import excitation_advice, fragility_text, loose_text, spread_text
from exact.workbench.htmlreport import _CSS

_DECISION_CLASS = {'go': 'ok', 'no-go': 'bad', 'undecided': 'warn'}


def _ci(row: dict[str, Any]) -> str:
    lo, hi = row['success_ci95']
    return f'{row["successes"]}/{row["episodes"]} ({100 * row["success_rate"]:.0f} %) [{_fmt(lo, 2)}, {_fmt(hi, 2)}]'


def _verdict_html(r: dict[str, Any]) -> list[str]:
    v = r['verdict']
    cls = _DECISION_CLASS[v['decision']]
    parts = [f'<p class="verdict">Decision: <span class="{cls}">{html.escape(v["decision"].upper())}</span> '
             f'&mdash; predicted success {_ci(v)}; {html.escape(v["reason"])}.</p>']
    if fragility_text(v):
        cls = 'bad' if v.get('fragile') else ''
        parts.append(f'<p class="near {cls}">Near the tolerance: {html.escape(fragility_text(v))}.</p>')
    if excitation_advice(r):
        parts.append(f'<p class="near">More excitation: {html.escape(excitation_advice(r))}.</p>')
    if spread_text(v):
        cls = 'bad' if v['model_spread']['fragile'] else ''
        parts.append(f'<p class="near {cls}">Model uncertainty: {html.escape(spread_text(v))}.</p>')
    if loose_text(r):
        parts.append(f'<p class="near bad">Loose parameters: {html.escape(loose_text(r))}.</p>')
    if 'adapted' in v:
        a = v['adapted']
        parts.append(f'<p>Decoded for the fitted model: <span class="{_DECISION_CLASS[a["decision"]]}">'
                     f'{html.escape(a["decision"].upper())}</span>, {_ci({**a, "episodes": v["episodes"]})}. '
                     f'Recommendation: {html.escape(v["recommendation"])}.</p>')
    return parts


def _rows_table(r: dict[str, Any]) -> str:
    body = []
    for row in r['closed_loop'].values():
        modes = ', '.join(f'{m} {n}' for m, n in row['failure_modes'].items() if m != 'success') or '-'
        body.append([html.escape(row['label']), html.escape(Path(row['plant']).name), _ci(row),
                     f'<span class="{_DECISION_CLASS[row["decision"]]}">{row["decision"]}</span>', html.escape(modes),
                     _fmt(row['tip_error_mean_m'], 2), _fmt(row.get('mean_done_step'), 0),
                     _fmt(row['mean_steps'], 0)])
    return _table_html(['row', 'plant', 'success [95 % CI]', 'decision', 'failure modes', 'mean final tip error [m]',
                        'steps to the task done (successes, mean)', 'mean steps'], body, left=2)


def _models_html(r: dict[str, Any]) -> list[str]:
    rmse = r['heldout_free_run_rmse_rad']
    rows = [[html.escape(name)] + [_fmt(v, 4) for v in values] for name, values in rmse.items()]
    parts = [f'<p>{html.escape(str(r["measurements"]["bags"]))} bags, {_fmt(r["excitation_s"], 0)} s of '
             f'measurements; model {html.escape(r["model_spec"])} -> {html.escape(r["fitted_model"])}</p>',
             _table_html(['held-out free-run RMSE [rad]', *JOINT_NAMES], rows)]
    hist = [[str(h['round']), html.escape(h['spec']), _fmt(sum(h['heldout_rmse_rad']) / 4, 4),
             _fmt(h['seconds'], 1), _fmt(h.get('diagnose_s'), 1), 'yes' if h['kept'] else 'no',
             html.escape(h.get('suggestion') or '-')] for h in r['fit_rounds']]
    parts.append(_table_html(['round', 'spec', 'mean RMSE [rad]', 'fit [s]', 'diagnose [s]', 'kept', 'suggestion'],
                             hist, left=2))
    dec = next((row['decoding'] for row in r['closed_loop'].values() if row.get('decoding')), None)
    if dec:
        dz = [[html.escape(k)] + [_fmt(dec[k][j], 3) for j in JOINT_NAMES]
              for k in ('training_dead_zone', 'machine_dead_zone')]
        held = [[html.escape(k), *[_fmt(dec[k][j], d) for j in JOINT_NAMES]]
                for k, d in (('drift_rad_s', 4), ('hold_counts', 0)) if k in dec]  # reports before the hold lack them
        parts.append(_table_html(['dead zone (probed); drift at neutral held', *JOINT_NAMES], dz + held))
    if r.get('parameters'):
        rows = [[html.escape(n), _fmt(p['value'], 6), _fmt(p['std'], 6),
                 _fmt(100 * p['std'] / abs(p['value']), 1) if p['value'] else '-'] for n, p in r['parameters'].items()]
        parts.append('<details><summary>fitted parameters with their jackknife standard errors (--spread)</summary>'
                     + _table_html(['parameter', 'value', 'std', 'std [% of value]'], rows) + '</details>')
    return parts


def _open_loop_html(r: dict[str, Any]) -> list[str]:
    if not r['open_loop']:
        return ['<p>Not run (give the policy\'s demonstration bags with --data).</p>']
    rows = [[html.escape(name), html.escape(Path(o['valve_model']).name if o.get('valve_model') else
                                            'none: joint targets followed as given'), html.escape(o['episode']),
             _fmt(o['joint_rmse_mean_rad']), _fmt(o['tip_error_mean_m'], 2), _fmt(o['tip_error_final_m'], 2),
             'yes' if o['passes'] else 'no'] for name, o in r['open_loop'].items()]
    return ['<p>The paper\'s protocol: joints integrated from the policy\'s actions by a valve model, images '
            'replayed from the held-out demonstration; "passes": the final tip within 0.3 m of the '
            'demonstration\'s.</p>',
            _table_html(['integrated by', 'model', 'episode', 'joint RMSE [rad]', 'mean tip error [m]',
                         'final tip error [m]', 'passes'], rows, left=3)]


def write_html(path: str | Path, result: dict[str, Any], episodes: dict[str, list[Any]]) -> Path:
    """Write the page to ``path`` (figures drawn into it, nothing else written)."""
    path = Path(path)
    r = result
    parts = [f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>exact pretest: '
             f'{html.escape(r["task"])}</title><style>{_CSS} .ok {{ color: #1b7a2e; }}</style></head><body>',
             f'<h1>Pretest of {html.escape(r["policy"])} ({html.escape(r["task"])})</h1>', *_verdict_html(r),
             '<h2>Closed loop in the virtual excavator</h2>', _rows_table(r)]
    if episodes:
        meta = {'task': r['task'], 'rows': [{'name': n, 'label': row['label']} for n, row in r['closed_loop'].items()]}
        with tempfile.TemporaryDirectory() as tmp:
            fig = eval_report.plot_closed_trajectories(Path(tmp) / 'trajectories.png', meta, episodes)
            parts.append(f'<figure>{_img(fig)}<figcaption>bucket-tip paths per row (green: success)</figcaption>'
                         '</figure>')
    parts += ['<h2>The machine\'s valve model</h2>', *_models_html(r), '<h2>Open-loop protocol (the paper)</h2>',
              *_open_loop_html(r), '<h2>Times</h2>',
              _table_html(['step', 'seconds'], [[html.escape(k), _fmt(v, 1)] for k, v in r['steps_s'].items()] +
                          [['total', _fmt(r['wall_time_s'], 1)]]),
              '<h2>Failure modes</h2><dl>']
    parts += [f'<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>' for k, v in r['modes'].items()]
    parts.append(f'</dl><p class="small">exact pretest, format {html.escape(r["format"])}</p></body></html>')
    path.write_text('\n'.join(parts))
    return path


__all__ = ['write_html']
