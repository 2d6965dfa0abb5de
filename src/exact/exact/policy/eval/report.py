"""Figures and the self-contained HTML report of ``exact eval`` (matplotlib Agg; PNGs embedded as base64).

Figures (all in the output directory):

- ``actions_offline.png``: demonstrated vs predicted action per joint over the held-out episode (the paper's
  Fig. 1c and Fig. 4), one line per row of the comparison.
- ``joints_offline.png``: recorded joints, the joints integrated from each row's actions, and the recorded
  actions integrated the same way (the protocol's own error).
- ``trajectory_offline.png`` / ``trajectory_closed_loop.png``: bucket-tip paths, top and side view.
- ``spectra.png``: Welch power spectra of the valve commands (offline: predicted vs demonstrated on the held-out
  episode; closed loop: the commands sent in all episodes vs the demonstrations), the 1 Hz line marked.
- ``baselines.png``: the comparison as bar charts (> 1 Hz errors, action L1, closed-loop success with 95 % CI).
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path
from typing import Any

import numpy as np

from exact.constants import JOINT_NAMES, N_JOINTS
from exact.machine import kinematics
from exact.policy.eval import metrics as em
from exact.world.worksite import load_worksite_config

FIGURES: dict[str, str] = {
    'actions_offline': 'Offline protocol: demonstrated vs predicted actions per joint (paper Fig. 1c / Fig. 4)',
    'joints_offline': 'Offline protocol: joints integrated from the actions vs the recording',
    'trajectory_offline': 'Offline protocol: bucket-tip trajectory',
    'trajectory_closed_loop': 'Closed loop: bucket-tip trajectories (green: success, red: failure)',
    'spectra': 'Power spectra of the valve commands (10 Hz sampling, 1 Hz marked)',
    'baselines': 'Baselines on the same data and protocol',
}

_DEMO = dict(color='black', lw=1.4)


def _plt():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def _colors(n: int) -> list[Any]:
    plt = _plt()
    cmap = plt.get_cmap('tab10')
    return [cmap(i % 10) for i in range(n)]


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    _plt().close(fig)
    return path


def _labels(metrics: dict[str, Any]) -> dict[str, str]:
    return {r['name']: r['label'] for r in metrics['rows']}


def plot_actions(path: Path, metrics: dict[str, Any], offline: dict[str, Any]) -> Path:
    plt = _plt()
    labels = _labels(metrics)
    unit = metrics['action_unit']
    fig, axes = plt.subplots(N_JOINTS, 1, figsize=(11, 9), sharex=True)
    first = next(iter(offline.values()))
    for j, ax in enumerate(axes):
        ax.plot(first.t, first.demo_actions[:, j], label='demonstration', **_DEMO)
        for (name, res), color in zip(offline.items(), _colors(len(offline))):
            ax.plot(res.t, res.actions[:, j], color=color, lw=1.0, label=labels[name])
        ax.set_ylabel(f'{JOINT_NAMES[j]} [{unit}]')
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=min(5, len(offline) + 1), loc='upper right')
    axes[-1].set_xlabel('time [s]')
    fig.suptitle(f'{metrics["task"]}, {metrics["held_out_episode"]}: ground truth vs predicted '
                 f'{"valve commands" if unit == "counts" else "joint targets"}', fontsize=10)
    return _save(fig, path)


def plot_joints(path: Path, metrics: dict[str, Any], offline: dict[str, Any]) -> Path:
    plt = _plt()
    labels = _labels(metrics)
    fig, axes = plt.subplots(N_JOINTS, 1, figsize=(11, 9), sharex=True)
    first = next(iter(offline.values()))
    for j, ax in enumerate(axes):
        ax.plot(first.t, first.demo_joints[:, j], label='recorded', **_DEMO)
        ax.plot(first.t, first.reference_joints[:, j], color='grey', ls='--', lw=1.0,
                label='recorded actions, integrated')
        for (name, res), color in zip(offline.items(), _colors(len(offline))):
            ax.plot(res.t, res.joints[:, j], color=color, lw=1.0, label=labels[name])
        ax.set_ylabel(f'{JOINT_NAMES[j]} [rad]')
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=min(5, len(offline) + 2), loc='upper right')
    axes[-1].set_xlabel('time [s]')
    model = metrics.get('valve_model')
    how = f'valve model {Path(model).name}' if model else 'predicted target = next joint position'
    fig.suptitle(f'joints from the first recorded pose, integrated from the actions ({how})', fontsize=10)
    return _save(fig, path)


def _draw_site(ax: Any) -> None:
    ter = load_worksite_config().terrain
    for zone, color, label in ((ter.dig_zone, 'saddlebrown', 'dig zone'), (ter.dump_zone, 'green', 'dump zone')):
        c = np.vstack([zone.corners(), zone.corners()[:1]])
        ax.fill(c[:, 0], c[:, 1], color=color, alpha=0.12)
        ax.text(zone.center_x, zone.center_y, label, ha='center', va='center', fontsize=7, color=color)
    ax.plot(ter.cone.x, ter.cone.y, marker='^', color='orangered', ms=9, ls='')
    ax.plot(0, 0, 'k+', ms=10)


def _tip_views(top: Any, side: Any, tip: np.ndarray, **style: Any) -> None:
    r = np.hypot(tip[:, 0], tip[:, 1])
    top.plot(tip[:, 0], tip[:, 1], **style)
    side.plot(r, tip[:, 2], **style)
    color = style.get('color')
    top.plot(tip[0, 0], tip[0, 1], 'o', color=color, ms=4)
    side.plot(r[0], tip[0, 2], 'o', color=color, ms=4)
    top.plot(tip[-1, 0], tip[-1, 1], 's', color=color, ms=4)
    side.plot(r[-1], tip[-1, 2], 's', color=color, ms=4)


def _finish_views(top: Any, side: Any) -> None:
    top.set_aspect('equal', adjustable='datalim')
    top.set_xlabel('x forward [m]')
    top.set_ylabel('y left [m]')
    side.axhline(0, color='saddlebrown', lw=0.8)
    side.set_xlabel('distance from swing axis [m]')
    side.set_ylabel('height [m]')
    for ax in (top, side):
        ax.grid(alpha=0.3)


def plot_offline_trajectory(path: Path, metrics: dict[str, Any], offline: dict[str, Any], machine: Any) -> Path:
    plt = _plt()
    labels = _labels(metrics)
    fig, (top, side) = plt.subplots(1, 2, figsize=(12, 5))
    _draw_site(top)
    first = next(iter(offline.values()))
    _tip_views(top, side, kinematics.bucket_tip(machine, first.demo_joints), label='recorded', **_DEMO)
    _tip_views(top, side, kinematics.bucket_tip(machine, first.reference_joints), color='grey', ls='--', lw=1.0,
               label='recorded actions, integrated')
    for (name, res), color in zip(offline.items(), _colors(len(offline))):
        _tip_views(top, side, kinematics.bucket_tip(machine, res.joints), color=color, lw=1.0, label=labels[name])
    _finish_views(top, side)
    side.legend(fontsize=7)
    fig.suptitle(f'offline protocol, {metrics["held_out_episode"]}: bucket tip (o start, square end)', fontsize=10)
    return _save(fig, path)


def plot_closed_trajectories(path: Path, metrics: dict[str, Any], closed: dict[str, list[Any]]) -> Path:
    plt = _plt()
    labels = _labels(metrics)
    n = len(closed)
    fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 8.5), squeeze=False)
    for c, (name, eps) in enumerate(closed.items()):
        top, side = axes[0, c], axes[1, c]
        _draw_site(top)
        for ep in eps:
            _tip_views(top, side, ep.tips, color='tab:green' if ep.success else 'tab:red', lw=0.7, alpha=0.7)
        _finish_views(top, side)
        ok = sum(e.success for e in eps)
        top.set_title(f'{labels[name]}: {ok}/{len(eps)} successes', fontsize=9)
    fig.suptitle(f'closed loop, {metrics["task"]}: bucket tip per episode (o start, square end)', fontsize=10)
    return _save(fig, path)


def plot_spectra(path: Path, metrics: dict[str, Any], offline: dict[str, Any], closed: dict[str, list[Any]],
                 demo_valves: list[np.ndarray], operator_valves: list[np.ndarray] | None) -> Path:
    plt = _plt()
    labels = _labels(metrics)
    colors = _colors(len(offline))
    with_closed = bool(closed) and bool(demo_valves)
    fig, axes = plt.subplots(2 if with_closed else 1, N_JOINTS, figsize=(15, 7.5 if with_closed else 4),
                             squeeze=False)
    first = next(iter(offline.values()))
    freqs, p_demo = em.psd(first.demo_actions)
    unit = metrics['action_unit']
    for j in range(N_JOINTS):
        ax = axes[0, j]
        ax.semilogy(freqs, p_demo[:, j] + 1e-30, label='demonstration', **_DEMO)
        for (name, res), color in zip(offline.items(), colors):
            ax.semilogy(freqs, em.psd(res.actions)[1][:, j] + 1e-30, color=color, lw=1.0, label=labels[name])
        ax.set_title(f'offline, {JOINT_NAMES[j]}', fontsize=9)
        ax.set_ylabel(f'PSD [{unit}$^2$/Hz]')
    if with_closed:
        long_eps = {name: [e.valves for e in eps if len(e.valves) >= 16] for name, eps in closed.items()}
        seqs = [v for vs in long_eps.values() for v in vs] + list(demo_valves)
        seg = min(em.WELCH_SEGMENT, min(len(v) for v in seqs))
        f2, p_d = em.mean_psd(demo_valves, segment=seg)
        p_op = None
        if operator_valves:
            ops = [v for v in operator_valves if len(v) >= seg]
            if ops:
                _, p_op = em.mean_psd(ops, segment=seg)
        for j in range(N_JOINTS):
            ax = axes[1, j]
            ax.semilogy(f2, p_d[:, j] + 1e-30, label='demonstrations (bags)', **_DEMO)
            if p_op is not None:
                ax.semilogy(f2, p_op[:, j] + 1e-30, color='grey', ls='--', lw=1.0, label='scripted operator')
            for (name, eps), color in zip(long_eps.items(), colors):
                if eps:
                    ax.semilogy(f2, em.mean_psd(eps, segment=seg)[1][:, j] + 1e-30, color=color, lw=1.0,
                                label=labels[name])
            ax.set_title(f'closed loop, {JOINT_NAMES[j]} (mean over episodes)', fontsize=9)
            ax.set_ylabel('PSD [counts$^2$/Hz]')
    for ax in axes.ravel():
        ax.axvline(em.HF_CUTOFF_HZ, color='crimson', ls=':', lw=1.2)
        ax.set_xlabel('frequency [Hz]')
        ax.grid(alpha=0.3, which='both')
    axes[0, 0].legend(fontsize=7)
    if with_closed:
        axes[1, 0].legend(fontsize=7)
    fig.suptitle(f'{metrics["task"]}: spectra of the {"valve commands" if unit == "counts" else "actions"} '
                 f'(dotted: {em.HF_CUTOFF_HZ:g} Hz)', fontsize=10)
    return _save(fig, path)


def plot_baselines(path: Path, metrics: dict[str, Any]) -> Path:
    plt = _plt()
    table = metrics['table']
    names = [r['label'] for r in table]
    colors = _colors(len(table))
    panels = [('hf_spectral_error_mean', 'offline > 1 Hz spectral error'),
              ('hf_tracking_error_mean', 'offline > 1 Hz tracking error'),
              ('action_l1_normalised', 'offline action L1 (normalised)')]
    has_closed = any(r['success_rate'] is not None for r in table)
    if has_closed:
        panels.append(('success_rate', 'closed-loop success rate (95 % CI)'))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.8), squeeze=False)
    x = np.arange(len(table))
    for ax, (key, title) in zip(axes[0], panels):
        values = np.array([np.nan if r[key] is None else r[key] for r in table], dtype=float)
        ax.bar(x, np.nan_to_num(values), color=colors)
        if key == 'success_rate':
            lo = [values[i] - (r['success_ci95'][0] or 0) for i, r in enumerate(table)]
            hi = [(r['success_ci95'][1] or 0) - values[i] for i, r in enumerate(table)]
            ax.errorbar(x, np.nan_to_num(values), yerr=[np.nan_to_num(lo), np.nan_to_num(hi)], fmt='none',
                        ecolor='black', capsize=3)
            ax.set_ylim(0, 1.05)
        for i, v in enumerate(values):
            ax.text(i, 0 if not np.isfinite(v) else v, '-' if not np.isfinite(v) else f'{v:.2f}', ha='center',
                    va='bottom', fontsize=7)
        ax.set_xticks(x, names, rotation=30, ha='right', fontsize=7)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3, axis='y')
    fig.suptitle(f'{metrics["task"]}: baselines (lower is better, except success)', fontsize=10)
    return _save(fig, path)


def write_all(out: Path, metrics: dict[str, Any], offline: dict[str, Any], closed: dict[str, list[Any]],
              demo_valves: list[np.ndarray], operator_valves: list[np.ndarray] | None, machine: Any) -> dict[str, str]:
    """Write every figure into ``out``; returns {figure name: path}. ``metrics`` needs rows, table, task."""
    out = Path(out)
    files = {
        'actions_offline': plot_actions(out / 'actions_offline.png', metrics, offline),
        'joints_offline': plot_joints(out / 'joints_offline.png', metrics, offline),
        'trajectory_offline': plot_offline_trajectory(out / 'trajectory_offline.png', metrics, offline, machine),
        'spectra': plot_spectra(out / 'spectra.png', metrics, offline, closed, demo_valves, operator_valves),
        'baselines': plot_baselines(out / 'baselines.png', metrics),
    }
    if closed:
        files['trajectory_closed_loop'] = plot_closed_trajectories(out / 'trajectory_closed_loop.png', metrics,
                                                                   closed)
    files['report'] = out / 'report.html'
    return {k: str(v) for k, v in files.items()}


# ----------------------------------------------------------------------------------------------------------
# HTML

_CSS = """
body { font-family: system-ui, sans-serif; margin: 24px; max-width: 1500px; color: #222; }
h1 { font-size: 22px; } h2 { font-size: 17px; margin-top: 28px; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 13px; margin: 8px 0; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; }
th { background: #f2f2f2; } td.l, th.l { text-align: left; }
img { max-width: 100%; border: 1px solid #ddd; margin: 6px 0; }
.ok { color: #1a7f37; } .bad { color: #b42318; } dt { font-weight: 600; margin-top: 6px; } dd { margin-left: 18px; }
figure { margin: 10px 0 22px 0; } figcaption { font-size: 13px; color: #555; }
"""

_DEFINITIONS = [
    ('action L1 (normalised)', 'mean over time and joints of |predicted - demonstrated action| / the normaliser\'s '
     'action std: the unit of the training and validation L1 (but of the executed, ensembled action).'),
    ('action L1 / RMSE per joint', 'the same in data units ([counts] for valve actions, [rad] for joint targets).'),
    ('joint RMSE', 'RMS difference [rad] between the joints integrated from the policy\'s actions (paper protocol) '
     'and the recorded joints. "reference" integrates the recorded actions the same way: the error of the protocol '
     'itself (valve model vs the plant that recorded the bag).'),
    ('tip error', 'distance [m] between the bucket tip of the integrated and of the recorded joints (mean, final).'),
    ('> 1 Hz spectral error', 'sum over f > 1 Hz of |P_pred - P_demo| / sum of P_demo (Welch spectra, 6.4 s '
     'segments), per joint; the table shows the mean over joints. Phase-insensitive: does the policy command the '
     'fast components the demonstrator commanded (the paper\'s "high-frequency components")? 0: the same spectrum '
     'above 1 Hz; 1: no fast content at all (a smooth prediction); > 1: more or other fast content. In the closed '
     'loop it compares the mean spectrum of the valve commands sent with that of the demonstrations.'),
    ('> 1 Hz tracking error', 'rms(highpass(pred - demo)) / rms(highpass(demo)) per joint; high-pass: zero-phase '
     '8th-order Butterworth at 1 Hz, 1 s at each end left out. Phase-sensitive: 0: the fast components are '
     'reproduced in phase; 1: as wrong as a perfectly smooth prediction; > 1: fast content out of phase or not in '
     'the demonstration. Under timing uncertainty the smooth (averaged) prediction minimises it, so it rewards '
     'ensembling; read it together with the spectral error.'),
    ('> 1 Hz power ratio', 'power above 1 Hz of the prediction / of the demonstration: < 1 too smooth.'),
    ('success', 'closed-loop episodes that meet the scripted operators\' criterion (exact.operators.criteria) at the '
     'end, with the 95 % Wilson interval. An episode ends at the step limit or once the machine, after moving, stood '
     'still for the configured time (same rule for every row).'),
    ('policy step p50 / p99', 'wall time of PolicyRunner.step (image preparation, the model when queried, '
     'ensembling) [ms]; the control period is 100 ms.'),
]


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '-'
    if isinstance(value, float):
        return f'{value:.{digits}f}'
    return html.escape(str(value))


def _table_html(header: list[str], rows: list[list[Any]], left: int = 1) -> str:
    head = ''.join(f'<th class="{"l" if i < left else ""}">{html.escape(h)}</th>' for i, h in enumerate(header))
    body = ''
    for row in rows:
        cells = ''.join(f'<td class="{"l" if i < left else ""}">{c}</td>' for i, c in enumerate(row))
        body += f'<tr>{cells}</tr>\n'
    thead = f'<thead><tr>{head}</tr></thead>' if any(header) else ''
    return f'<table>{thead}<tbody>\n{body}</tbody></table>'


def _img(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode('ascii')
    return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}">'


def _per_joint_rows(metrics: dict[str, Any], keys: list[tuple[str, str, int]]) -> str:
    rows = []
    for row in metrics['rows']:
        off = metrics['offline'][row['name']]
        for key, label, digits in keys:
            values = off.get(key) or {}
            rows.append([html.escape(row['label']), html.escape(label)] +
                        [_fmt(values.get(j), digits) for j in metrics['joints']])
    return _table_html(['row', 'metric'] + list(metrics['joints']), rows, left=2)


def write_html(path: str | Path, metrics: dict[str, Any], figure_dir: str | Path) -> Path:
    """The report: summary, comparison table, per-joint metrics, figures (embedded), definitions."""
    path, figure_dir = Path(path), Path(figure_dir)
    m = metrics
    unit = m['action_unit']
    cl = m['closed_loop']
    info = [
        ('task', m['task']), ('checkpoint', f'{m["checkpoint"]} (step {m["checkpoint_step"]}, '
                                            f'{m["checkpoint_revision"]})'),
        *([('averaged with', ', '.join(m['checkpoints'][1:]))] if len(m.get('checkpoints', [])) > 1 else []),
        ('offline episode', f'{m["held_out_episode"]}' + (' (USED IN TRAINING: not a test)'
                                                          if m['held_out_seen_in_training'] else ' (held out)')),
        ('training episodes', ', '.join(m['train_episodes']) or '-'),
        ('inputs', f'{", ".join(m["image_streams"])} at {m["image_size"][0]}x{m["image_size"][1]} (recorded '
                   f'{m["recorded_image_size"][0]}x{m["recorded_image_size"][1]}); actions: {m["action_mode"]} '
                   f'[{unit}], chunk {m["chunk_size"]}'),
        ('offline integration', m['valve_model'] or 'joint targets: predicted target = next joint position'),
    ]
    dec = m.get('machine_decoding')
    if dec:
        info.append(('valve decoding', f'for the machine model {dec["machine_model"]} (trained on '
                                       f'{dec["training_plant"]}; dead zones {dec["machine_dead_zone"]}; drift '
                                       f'at neutral held {dec.get("drift_rad_s", "-")} rad/s)'))
    cfg = cl.get('config', {})
    if cfg.get('episodes'):
        starts = cl.get('start_states', {})
        info.append(('closed loop', f'{cfg["episodes"]} start states, seeds {cfg["seed_base"]}..'
                                    f'{cfg["seed_base"] + cfg["episodes"] - 1}; plant {cfg["plant"]}; rendered at '
                                    f'{cl.get("render_resolution")}; step limit {cl.get("max_steps")}; ends after '
                                    f'{cfg["still_s"]} s still'))
        info.append(('start states vs training', f'closest training start {_fmt(starts.get("min_joint_distance_to_training_start_rad"))} rad '  # noqa: E501
                                                 f'away (median {_fmt(starts.get("median_joint_distance_to_training_start_rad"))}); '  # noqa: E501
                                                 f'{starts.get("training_seeds_checked", 0)} generation seeds checked'))
        ref = cl.get('operator_reference')
        if ref:
            info.append(('scripted operator, same starts', f'{ref["successes"]}/{ref["episodes"]} successes, '
                                                           f'mean {ref["mean_steps"]:.0f} steps'))
    parts = [f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>exact eval: {html.escape(m["task"])}'
             f'</title><style>{_CSS}</style></head><body>',
             f'<h1>Policy evaluation: {html.escape(m["task"])}</h1>',
             _table_html(['', ''], [[html.escape(k), html.escape(str(v))] for k, v in info], left=2)]

    parts.append('<h2>Comparison</h2>')
    rows = []
    for r in m['table']:
        ok = '-' if r['success_rate'] is None else (
            f'<span class="{"ok" if r["success_rate"] >= 0.8 else "bad"}">{r["successes"]}/{r["episodes"]} '
            f'({100 * r["success_rate"]:.0f} %)</span> [{_fmt(r["success_ci95"][0], 2)}, '
            f'{_fmt(r["success_ci95"][1], 2)}]')
        rows.append([html.escape(r['label']), html.escape(r['execution']), _fmt(r['action_l1_normalised']),
                     _fmt(r['joint_rmse_mean_rad']), _fmt(r['tip_error_mean_m'], 2), _fmt(r['hf_spectral_error_mean']),
                     _fmt(r['hf_tracking_error_mean']), ok, _fmt(r['closed_valve_hf_spectral_error_mean']),
                     f'{_fmt(r["step_p50_ms"], 1)} / {_fmt(r["step_p99_ms"], 1)}'])
    parts.append(_table_html(['row', 'execution', 'action L1 (norm.)', 'joint RMSE [rad]', 'tip error [m]',
                              '> 1 Hz spectral error', '> 1 Hz tracking error', 'closed-loop success [95 % CI]',
                              'closed-loop > 1 Hz spectral error', 'policy step p50 / p99 [ms]'], rows, left=2))
    change = m.get('hf_change', {}).get('rows', {})
    if change:
        crow = []
        labels = {r['name']: r['label'] for r in m['rows']}
        for name, c in change.items():
            crow.append([html.escape(labels[name]), _fmt(c['offline_hf_spectral_error']),
                         _pct(c['offline_hf_spectral_error_change']), _fmt(c['offline_hf_tracking_error']),
                         _pct(c['offline_hf_tracking_error_change']), _fmt(c.get('closed_valve_hf_spectral_error')),
                         _pct(c.get('closed_valve_hf_spectral_error_change'))])
        parts.append('<p>Against plain ACT (negative change = lower error above 1 Hz):</p>')
        parts.append(_table_html(['row', 'offline > 1 Hz spectral error', 'change', 'offline > 1 Hz tracking error',
                                  'change', 'closed-loop > 1 Hz spectral error', 'change'], crow))

    parts.append('<h2>Offline protocol, per joint</h2>')
    parts.append(_per_joint_rows(m, [('action_l1', f'action L1 [{unit}]', 2),
                                     ('action_rmse', f'action RMSE [{unit}]', 2),
                                     ('joint_rmse_rad', 'joint RMSE [rad]', 3),
                                     ('reference_joint_rmse_rad', 'reference joint RMSE [rad]', 3),
                                     ('hf_spectral_error', '> 1 Hz spectral error', 3),
                                     ('hf_tracking_error', '> 1 Hz tracking error', 3),
                                     ('hf_power_ratio', '> 1 Hz power ratio', 3)]))

    parts.append('<h2>Figures</h2>')
    for name, caption in FIGURES.items():
        file = figure_dir / f'{name}.png'
        if file.is_file():
            parts.append(f'<figure>{_img(file)}<figcaption>{html.escape(caption)} ({file.name})</figcaption>'
                         '</figure>')

    if cl.get('rows'):
        parts.append('<h2>Closed-loop episodes</h2>')
        for row in m['rows']:
            res = cl['rows'].get(row['name'])
            if not res:
                continue
            eps = res['episodes_detail']
            body = [[str(e['index']), str(e['seed']), f'<span class="{"ok" if e["success"] else "bad"}">'
                     f'{"yes" if e["success"] else "no"}</span>', str(e['steps']), e['reason'],
                     html.escape(e['detail'])] for e in eps]
            parts.append(f'<details><summary>{html.escape(row["label"])}: {res["successes"]}/{res["episodes"]} '
                         f'successes, ends: {res["reasons"]}</summary>')
            parts.append(_table_html(['episode', 'seed', 'success', 'steps', 'end', 'criterion'], body))
            parts.append('</details>')

    parts.append('<h2>What the metrics mean</h2><dl>')
    for term, text in _DEFINITIONS:
        parts.append(f'<dt>{html.escape(term)}</dt><dd>{html.escape(text)}</dd>')
    parts.append('</dl>')
    parts.append(f'<p style="font-size:12px;color:#777">exact eval, format {html.escape(m["format"])}; metrics in '
                 f'{html.escape(Path(m["files"]["metrics"]).name)}</p></body></html>')
    path.write_text('\n'.join(parts))
    return path


def _pct(value: Any) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '-'
    return f'{100 * value:+.0f} %'


__all__ = ['FIGURES', 'plot_actions', 'plot_baselines', 'plot_closed_trajectories', 'plot_joints',
           'plot_offline_trajectory', 'plot_spectra', 'write_all', 'write_html']
