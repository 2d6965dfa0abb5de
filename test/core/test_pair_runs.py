"""tools/pair_runs.py: a chunked campaign's machine runs (exact eval) joined with its predictions (exact pretest)
start by start; missing or doubled starts are named, never silently dropped."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location('pair_runs', ROOT / 'tools/pair_runs.py')
pair_runs = importlib.util.module_from_spec(spec)
spec.loader.exec_module(pair_runs)


def _episode(seed, err, dumped=1.0, steps=400, done=None):
    ok = err <= 0.3 and dumped >= 0.5
    return {'seed': seed, 'success': ok, 'tip_error_m': err, 'dumped_m3': dumped, 'steps': steps,
            'done_step': done if ok else None}


def _write(folder: Path, kind: str, eps: list[dict], task: str = 'dig_dump_return') -> Path:
    folder.mkdir(parents=True)
    if kind == 'eval':
        data = {'task': task, 'closed_loop': {'rows': {'act': {'episodes_detail': eps}}}}
        (folder / 'eval_metrics.json').write_text(json.dumps(data))
    else:
        data = {'task': task, 'closed_loop': {'fitted': {'episodes_detail': eps}}}
        (folder / 'pretest.json').write_text(json.dumps(data))
    return folder


def test_chunks_pair_by_seed_with_gap_agreement_and_near_tolerance(tmp_path, capsys):
    m1 = _write(tmp_path / 'm1', 'eval', [_episode(1, 0.29), _episode(2, 0.31, steps=380)])
    m2 = _write(tmp_path / 'm2', 'eval', [_episode(3, 0.10), _episode(4, 0.20, dumped=0.4)])
    p = _write(tmp_path / 'p', 'pretest', [_episode(4, 0.20), _episode(3, 0.12), _episode(2, 0.30),
                                           _episode(1, 0.32)])
    row = pair_runs.pair_row('worn', [m1, m2], [p])
    assert row['starts'] == 4 and row['seeds'] == [1, 4]
    assert row['machine']['successes'] == 2 and row['predicted']['successes'] == 3 and row['gap_points'] == 25.0
    assert row['agree'] == 1  # only start 3 agrees (1: machine yes, 2: prediction yes, 4: the machine dumped 0.4)
    assert row['tip_error_diff_mean_m'] == pytest.approx((0.03 - 0.01 + 0.02 + 0.0) / 4)
    assert row['machine']['mean_steps'] == pytest.approx(395.0)
    # near (|margin| < 0.1): machine starts 1, 2 (0.29, 0.31 m) and 4 (0.4 m^3 of 0.5: margin -0.2, not near)
    assert row['machine']['near_tolerance'] == 2 and row['predicted']['near_tolerance'] == 2  # 0.30, 0.32 m
    out = tmp_path / 'out'
    assert pair_runs.main(['--row', 'worn', str(m1), str(m2), '--', str(p), '-o', str(out)]) == 0
    text = (out / 'pairs.md').read_text()
    assert '| worn | 4 | 2/4 | 3/4 | +25 | 1/4 |' in text and text in capsys.readouterr().out
    assert json.loads((out / 'pairs.json').read_text())[0]['agree'] == 1


def test_machine_runs_decoded_for_a_fitted_model_pair_with_the_adapted_prediction(tmp_path):
    """exact eval --machine-model on the machine pairs with exact pretest --adapt's 'fitted_adapted' row, not its
    as-trained 'fitted' row; a row mixing decoded and as-trained machine runs, or a prediction without the adapted
    row, is an error naming the folders."""
    m = _write(tmp_path / 'm', 'eval', [_episode(1, 0.2), _episode(2, 0.25)])
    data = json.loads((m / 'eval_metrics.json').read_text())
    (m / 'eval_metrics.json').write_text(json.dumps({**data, 'machine_decoding': {'machine_model': 'fitted.yaml'}}))
    p = tmp_path / 'p'
    p.mkdir()
    (p / 'pretest.json').write_text(json.dumps({'task': 'dig_dump_return', 'closed_loop': {
        'fitted': {'episodes_detail': [_episode(1, 0.9), _episode(2, 0.9)]},  # as trained: stalled far away
        'fitted_adapted': {'episodes_detail': [_episode(1, 0.21), _episode(2, 0.35)]}}}))
    row = pair_runs.pair_row('worn decoded', [m], [p])
    assert row['decoded'] and row['predicted']['successes'] == 1 and row['agree'] == 1
    assert row['tip_error_diff_mean_m'] == pytest.approx((0.01 + 0.10) / 2)
    plain = _write(tmp_path / 'plain', 'eval', [_episode(3, 0.2)])
    with pytest.raises(pair_runs.PairError, match=r'decoded for a fitted model and as trained in one row: decoded '
                                                  r"\[.*/m'\], as trained \[.*/plain'\]"):
        pair_runs.pair_row('mixed', [m, plain], [p])
    unadapted = _write(tmp_path / 'unadapted', 'pretest', [_episode(1, 0.2), _episode(2, 0.2)])
    with pytest.raises(pair_runs.PairError, match='unadapted/pretest.json: no closed-loop episodes at '
                                                  'closed_loop/fitted_adapted .*run exact pretest --adapt'):
        pair_runs.pair_row('worn decoded', [m], [unadapted])
    assert not pair_runs.pair_row('as trained', [plain], [_write(tmp_path / 'p3', 'pretest', [_episode(3, 0.3)])])[
        'decoded']


def test_missing_or_doubled_starts_and_bad_folders_are_named(tmp_path, capsys):
    m = _write(tmp_path / 'm', 'eval', [_episode(1, 0.2), _episode(2, 0.2)])
    p = _write(tmp_path / 'p', 'pretest', [_episode(1, 0.2)])
    with pytest.raises(pair_runs.PairError, match=r'machine only: \[2\]; prediction only: \[\]'):
        pair_runs.pair_row('worn', [m], [p])
    again = _write(tmp_path / 'again', 'eval', [_episode(2, 0.25)])
    with pytest.raises(pair_runs.PairError, match='start 2 is in both .*m and .*again'):
        pair_runs.pair_row('worn', [m, again], [p])
    (tmp_path / 'empty').mkdir()
    assert pair_runs.main(['--row', 'x', str(tmp_path / 'empty'), '--', str(p)]) == 1
    assert 'empty: neither eval_metrics.json nor pretest.json' in capsys.readouterr().err
    assert pair_runs.main(['--row', 'x', str(m), str(p)]) == 1
    assert 'no "--" between' in capsys.readouterr().err
    (tmp_path / 'bad').mkdir()
    (tmp_path / 'bad' / 'pretest.json').write_text(json.dumps({'task': 'reach', 'closed_loop': {}}))
    with pytest.raises(pair_runs.PairError, match='bad/pretest.json: no closed-loop episodes at closed_loop/fitted'):
        pair_runs.episodes(tmp_path / 'bad')


def test_steps_to_the_task_done_compare_the_starts_both_sides_finished(tmp_path):
    m = _write(tmp_path / 'm', 'eval', [_episode(1, 0.1, steps=500, done=300), _episode(2, 0.1, steps=520, done=310),
                                        _episode(3, 0.5, steps=1000)])
    p = _write(tmp_path / 'p', 'pretest', [_episode(1, 0.1, steps=900, done=320), _episode(2, 0.5, steps=1000),
                                           _episode(3, 0.1, steps=600, done=100)])
    row = pair_runs.pair_row('cold', [m], [p])
    assert row['done_starts'] == 1  # start 1 only: 2 failed in the prediction, 3 on the machine
    assert row['machine']['mean_done_step'] == 300 and row['predicted']['mean_done_step'] == 320
    assert '| 673 (300) / 833 (320) |' in pair_runs.markdown([row])
    assert '| 0.233 / 0.233 (+0.000, 0.400) | 1.000 / 1.000 (+0.000, 0.000) |' in pair_runs.markdown([row])
    old = _write(tmp_path / 'old', 'eval', [{**_episode(1, 0.1), 'done_step': None}])  # recorded before done_step
    row = pair_runs.pair_row('cold', [old], [_write(tmp_path / 'old_p', 'pretest', [_episode(1, 0.1, done=5)])])
    assert row['done_starts'] == 0 and '| 400 / 400 |' in pair_runs.markdown([row])


def test_dig_dump_episodes_without_a_tip_error_pair_on_the_dumped_soil(tmp_path):
    def dd(seed, dumped):  # exact eval / exact pretest write dig_dump's tip error as null
        return {'seed': seed, 'success': dumped >= 0.5, 'tip_error_m': None, 'dumped_m3': dumped, 'steps': 600,
                'done_step': 400 if dumped >= 0.5 else None}
    m = _write(tmp_path / 'm', 'eval', [dd(1, 1.0), dd(2, 0.47)], task='dig_dump')
    p = _write(tmp_path / 'p', 'pretest', [dd(1, 0.9), dd(2, 0.53)], task='dig_dump')
    row = pair_runs.pair_row('cold', [m], [p])
    assert row['machine']['successes'] == 1 and row['predicted']['successes'] == 2 and row['agree'] == 1
    assert row['dumped_diff_mean_m3'] == pytest.approx(-0.02)  # -0.1 and +0.06
    assert row['dumped_diff_sd_m3'] == pytest.approx(0.1131, abs=1e-4)
    assert row['machine']['near_tolerance'] == 1 and row['predicted']['near_tolerance'] == 1  # 0.47, 0.53 of 0.5
    assert '| - | 0.735 / 0.715 (-0.020, 0.113) | 600 (400) / 600 (400) |' in pair_runs.markdown([row])
