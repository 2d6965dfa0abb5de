"""A self-contained HTML report of a comparison and a diagnosis: one file, images as base64 PNG, no scripts,
no external resources.

Sections: the data (bags, split, warnings); the models side by side (table and a bar chart of the held-out
free-run RMSE falling from model to model); measured against modelled joint positions on a held-out
segment; and for the diagnosed model, per joint, the residual against the command and against the variable
it depends on most, the residual-command cross-correlation and the residual autocorrelation with their
99 % bands, the ranked candidate effects with their evidence, and what stays unexplained.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from exact.constants import JOINT_NAMES
from exact.workbench.diagnosis import DiagnoseConfig, Diagnosis, diagnose
from exact.workbench.metrics import Comparison, compare

_CSS = '''
body { font-family: sans-serif; margin: 24px auto; max-width: 1200px; color: #222; }
h1 { font-size: 22px; } h2 { font-size: 18px; margin-top: 28px; border-bottom: 1px solid #ccc; }
h3 { font-size: 15px; margin-bottom: 4px; }
table { border-collapse: collapse; font-size: 12px; margin: 8px 0; }
th, td { border: 1px solid #ccc; padding: 3px 6px; text-align: right; }
th { background: #f0f0f0; } td.l, th.l { text-align: left; }
tr.sig td { background: #e8f5e9; }
.verdict { font-weight: bold; margin: 4px 0; } .warn { color: #a15c00; } .bad { color: #b00020; }
img { max-width: 100%; display: block; margin: 6px 0; } .small { font-size: 12px; color: #555; }
'''


def _png(fig) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format='png', dpi=80, bbox_inches='tight')
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode('ascii')


def _img(b64: str, alt: str) -> str:
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{b64}">'


def _e(x) -> str:
    return html.escape(str(x))


def _bar_chart(comp: Comparison) -> str:
    import matplotlib.pyplot as plt

    names = comp.names
    rmse = np.array([e.free_run.rmse for e in comp.evals])  # (models, 4)
    fig, ax = plt.subplots(figsize=(10, 3.6))
    width = 0.8 / len(names)
    x = np.arange(4)
    for i, name in enumerate(names):
        ax.bar(x + (i - (len(names) - 1) / 2) * width, rmse[i], width, label=name)
    ax.set_xticks(x, JOINT_NAMES)
    ax.set_ylabel('held-out free-run RMSE [rad]')
    if np.nanmax(rmse) / max(np.nanmin(rmse[rmse > 0]) if np.any(rmse > 0) else 1, 1e-12) > 30:
        ax.set_yscale('log')
    ax.legend(fontsize=8, loc='upper right')
    ax.set_title('error from model to model (lower is better)')
    ax.grid(axis='y', alpha=0.3)
    return _png(fig)


def _time_series(comp: Comparison) -> tuple[str, str]:
    import matplotlib.pyplot as plt

    name, t, q, _ = comp.evals[0].traces[0]
    fig, axes = plt.subplots(4, 1, figsize=(10, 8), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t, q[:, j], 'k', lw=2, label='measured')
        for f, e in zip(comp.fits, comp.evals):
            ax.plot(t, e.traces[0][3][:, j], lw=1, label=f.spec)
        ax.set_ylabel(f'{JOINT_NAMES[j]} [rad]')
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc='best')
    axes[-1].set_xlabel('time [s]')
    fig.suptitle(f'{name}: measured joints and free runs from the valve commands alone')
    fig.tight_layout()
    return _png(fig), name


def _joint_figure(diag: Diagnosis, j: int) -> str:
    import matplotlib.pyplot as plt

    jd = diag.joints[j]
    jr = jd.residual
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.2))
    e = jr.residual
    ok = np.isfinite(e)
    cmd = jr.test('command')
    ax = axes[0]
    if ok.any() and len(jr.command) == len(e):
        idx = np.flatnonzero(ok)
        if len(idx) > 3000:
            idx = idx[np.linspace(0, len(idx) - 1, 3000).astype(int)]
        ax.plot(jr.command[idx], e[idx], '.', color='0.6', ms=2, label='samples')
    if cmd is not None and len(cmd.centers):
        ax.plot(cmd.centers, cmd.values, 'r-o', ms=3, label='mean per bin')
    ax.set_title(f'residual vs {JOINT_NAMES[j]} command', fontsize=9)
    ax.set_xlabel('V - 8190 [counts]')
    ax.set_ylabel('measured - model [rad/s]')
    ax.axhline(0, color='k', lw=0.5)
    # strongest other dependence
    others = [t for t in jr.tests if t.key != 'command' and len(t.centers)]
    ax = axes[1]
    if others:
        best = max(others, key=lambda t: t.r2)
        ax.plot(best.centers, best.values, 'b-o', ms=3)
        ax.axhline(1.0 if best.kind == 'gain' else 0.0, color='k', lw=0.5)
        ax.set_title(f'{best.label} ({100 * best.r2:.0f}% of residual power)', fontsize=9)
        ax.set_xlabel(f'{best.label} [{best.unit}]')
        ax.set_ylabel('measured / model speed' if best.kind == 'gain' else 'mean residual [rad/s]')
    for ax, c, title in ((axes[2], jr.xcorr, 'residual-command cross-correlation'),
                         (axes[3], jr.acorr, 'residual autocorrelation')):
        ax.bar(c.lags, c.values, width=0.8, color='gray')
        ax.axhline(c.band, color='r', ls='--', lw=1, label='99% band')
        ax.axhline(-c.band, color='r', ls='--', lw=1)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel('lag [steps] (positive: command leads)' if c is jr.xcorr else 'lag [steps]')
        ax.legend(fontsize=7)
    if ok.any() and cmd is not None:
        axes[0].legend(fontsize=7)
    fig.suptitle(f'{JOINT_NAMES[j]}: residual of {diag.spec} (refitted reference)', fontsize=10)
    fig.tight_layout()
    return _png(fig)


def _comparison_table(comp: Comparison) -> str:
    rows = ['<table><tr><th class="l">model</th>' + ''.join(
        f'<th colspan="3">{j}</th>' for j in JOINT_NAMES) + '</tr>',
        '<tr><th></th>' + ''.join('<th>fit %</th><th>RMSE [rad]</th><th>worst [rad]</th>' for _ in JOINT_NAMES)
        + '</tr>']
    for f, e in zip(comp.fits, comp.evals):
        m = e.free_run
        rows.append(f'<tr><td class="l">{_e(f.spec)}</td>' + ''.join(
            f'<td>{m.fit[j]:.1f}</td><td>{m.rmse[j]:.4g}</td><td>{m.worst[j]:.4g}</td>' for j in range(4)) + '</tr>')
    rows.append('</table>')
    one = ['<table><tr><th class="l">model (one-step velocity)</th>' + ''.join(
        f'<th colspan="2">{j}</th>' for j in JOINT_NAMES) + '</tr>']
    for f, e in zip(comp.fits, comp.evals):
        m = e.one_step
        one.append(f'<tr><td class="l">{_e(f.spec)}</td>' + ''.join(
            f'<td>{m.fit[j]:.1f} %</td><td>{m.rmse[j]:.4g} rad/s</td>' for j in range(4)) + '</tr>')
    one.append('</table>')
    return '\n'.join(rows + one)


def _diagnosis_html(diag: Diagnosis) -> list[str]:
    out = [f'<h2>Diagnosis of {_e(diag.spec)}</h2>']
    out += [f'<p class="warn">{_e(n)}</p>' for n in diag.notes]
    sug = diag.suggestion()
    if sug:
        out.append(f'<p>Next model to try: <code>{_e(sug)}</code></p>')
    elif diag.nothing_missing:
        out.append('<p>Nothing missing: no candidate effect cuts the held-out error and the residual shows no '
                   'structure.</p>')
    for j, jd in enumerate(diag.joints):
        ref = jd.reference['free_run']
        out.append(f'<h3>{jd.joint}: free-run RMSE {ref["rmse"]:.4g} rad, fit {ref["fit_pct"]:.1f} %</h3>')
        cls = 'verdict bad' if jd.missing or jd.not_explained else 'verdict'
        out.append(f'<p class="{cls}">{_e(jd.verdict)}</p>')
        if jd.missing is not None and jd.missing.evidence:
            out.append(f'<p>{_e(jd.missing.evidence)}</p>')
        for ne in jd.not_explained:
            out.append(f'<p class="bad">not explained: {_e(ne["text"])}</p>')
        for ne in jd.remaining:
            out.append(f'<p class="small">also: {_e(ne["text"])}</p>')
        out.append(_img(_joint_figure(diag, j), f'{jd.joint} residual analysis'))
        rows = ['<table><tr><th>rank</th><th class="l">effect</th><th class="l">fitted</th><th>RMSE before [rad]</th>'
                '<th>after [rad]</th><th>reduction</th><th>F-test p</th><th class="l">evidence</th></tr>']
        for r, c in enumerate(jd.candidates, 1):
            rows.append(f'<tr class="{"sig" if c.significant else ""}"><td>{r}</td><td class="l">{_e(c.effect)}</td>'
                        f'<td class="l">{_e(c.summary)}</td><td>{c.rmse_before:.4g}</td><td>{c.rmse_after:.4g}</td>'
                        f'<td>{100 * c.reduction:+.0f} %</td><td>{c.p_value:.2g}</td>'
                        f'<td class="l">{_e(c.evidence)}</td></tr>')
        rows.append('</table>')
        out.append('\n'.join(rows))
    if diag.skipped:
        out.append('<p class="small">Not tried: ' + '; '.join(f'{_e(k)}: {_e(v)}' for k, v in diag.skipped.items())
                   + '</p>')
    return out


def render_report(comparison: Comparison | None = None, diagnosis: Diagnosis | None = None,
                  title: str = 'ExACT valve-model workbench') -> str:
    """The report as an HTML string (see the module docstring)."""
    import matplotlib

    matplotlib.use('Agg')
    data = (comparison.data if comparison is not None else diagnosis.data if diagnosis is not None else None)
    if data is None:
        raise ValueError('render_report: give a comparison, a diagnosis or both')
    parts = ['<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">',
             f'<title>{_e(title)}</title><style>{_CSS}</style></head><body>', f'<h1>{_e(title)}</h1>',
             f'<p>{data["bags"]} bags, {data["segments"]} segments; fit on {data["fit"]["segments"]} segments '
             f'({data["fit"]["samples"]} samples), scored on {data["heldout"]["segments"]} held-out segments '
             f'({data["heldout"]["samples"]} samples: {_e(", ".join(data["heldout"]["names"]))}); '
             f'grid {data["dt"]} s.</p>']
    parts += [f'<p class="warn">warning: {_e(w)}</p>' for w in data['warnings']]
    parts += [f'<p class="small">{_e(n)}</p>' for n in data['notes']]
    if comparison is not None:
        parts.append('<h2>Models against the measurements (held-out episodes)</h2>')
        parts.append('<p class="small">Free run: joint positions simulated from the valve commands alone, starting '
                     'at the measured initial state. NRMSE fit % = 100 (1 - ||y - yhat|| / ||y - mean y||).</p>')
        parts.append(_comparison_table(comparison))
        parts.append(_img(_bar_chart(comparison), 'held-out free-run RMSE per model'))
        ts, name = _time_series(comparison)
        parts.append(f'<h2>Measured against modelled: {_e(name)}</h2>')
        parts.append(_img(ts, 'measured and simulated joint positions'))
    if diagnosis is not None:
        parts += _diagnosis_html(diagnosis)
    parts.append('</body></html>')
    return '\n'.join(parts)


def write_report(path: str | Path, comparison: Comparison | None = None, diagnosis: Diagnosis | None = None,
                 title: str = 'ExACT valve-model workbench') -> Path:
    """Write the report to ``path`` (one self-contained HTML file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render_report(comparison, diagnosis, title), encoding='utf-8')
    return path


def report(ds, models: Sequence, path: str | Path, diagnose_model: int = -1, candidates: Sequence = (),
           title: str = 'ExACT valve-model workbench', polish: bool = False):
    """Compare ``models`` on ``ds``, diagnose one of them (index, default the last) and write the report.

    Returns (path, comparison, diagnosis).
    """
    comp = compare(ds, models, polish=polish)
    diag = diagnose(ds, comp.fits[diagnose_model].model, candidates=candidates, config=DiagnoseConfig(polish=polish))
    diag.spec = comp.fits[diagnose_model].spec
    return write_report(path, comp, diag, title), comp, diag
