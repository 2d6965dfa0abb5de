"""exact.workbench: specs, fit (Eq. 1 recovered), compare, the fitted YAML on the virtual excavator, the CLI."""

import json

import numpy as np
import pytest

from exact.config import ConfigError
from exact.hydraulics import PAPER_COEFFS, load_model
from exact.workbench import compare, diagnose, fit_model, load_dataset, parse_spec
from exact.workbench.cli import main as model_cli
from exact.workbench.metrics import Metrics, evaluate, free_run
from exact.workbench.scenarios import record

A = np.array([PAPER_COEFFS[j] for j in PAPER_COEFFS])  # (4, 2): a, b per joint


@pytest.fixture(scope='module')
def linear_bags(tmp_path_factory):
    """An identification session on the virtual excavator with the paper's linear plant + sensor noise."""
    return record('paper_linear', 11, tmp_path_factory.mktemp('wb') / 'linear', episodes=8, steps=300)


@pytest.fixture(scope='module')
def linear_ds(linear_bags):
    return load_dataset(linear_bags)


def test_spec_grammar():
    ms = parse_spec('linear+delay@boom,stick(delay_s=0.3)+saturation(boom.max_speed=0.2,shape=tanh)')
    m = ms.model
    assert [e.name for e in m.effects] == ['delay', 'saturation'] and not ms.fixed
    assert m.params()['delay.stick.delay_s'] == 0.3 and m.effect('delay').joints == ('boom', 'stick')
    assert m.params()['saturation.boom.max_speed'] == 0.2 and m.effect('saturation').options.shape == 'tanh'
    assert ms.given == {'delay.boom.delay_s', 'delay.stick.delay_s', 'saturation.boom.max_speed'}
    # effects are put in physical chain order whatever the order written
    assert [e.name for e in parse_spec('linear+flow_sharing+dead_zone+delay').model.effects] == \
        ['delay', 'dead_zone', 'flow_sharing']
    assert parse_spec('paper_linear').fixed and not parse_spec('paper_linear+delay').fixed
    for bad, msg in (('linear+stiction', 'unknown effect'), ('linear+delay@elbow', 'unknown joint'),
                     ('linear+delay(tau=1)', 'has no parameter or option'), ('delay+linear', 'only be the first'),
                     ('linear++delay', 'empty term'), ('linear+delay(delay_s=x)', 'not a number')):
        with pytest.raises(ConfigError, match=msg):
            parse_spec(bad)


def test_fit_recovers_eq1_within_one_percent_and_nothing_is_missing(linear_ds):
    out = fit_model('linear', linear_ds)
    p = out.model.params()
    got = np.array([[p[f'base.{j}.a'], p[f'base.{j}.b']] for j in PAPER_COEFFS])
    np.testing.assert_allclose(got, A, rtol=0.01)
    diag = diagnose(linear_ds, out.model)
    assert diag.nothing_missing, diag.format()
    assert diag.suggestion() is None
    for jd in diag.joints:
        assert jd.verdict.startswith('nothing missing') and jd.candidates  # every candidate was tried
        assert all(not c.significant for c in jd.candidates)
    assert 'payload' in diag.skipped and 'no payload measure' in diag.skipped['payload']


def test_metrics_definitions_and_free_run_limits(linear_ds):
    y = np.array([[0.0, 1, 2, 3]] * 2 + [[1.0, 2, 3, 4]] * 2)
    m = Metrics.of([y], [y + 0.1])
    np.testing.assert_allclose(m.rmse, 0.1)
    np.testing.assert_allclose(m.fit, 100 * (1 - np.linalg.norm(np.full(4, 0.1)) / np.linalg.norm(y[:, 0] - 0.5)))
    seg = linear_ds.segments[0]
    model = parse_spec('paper_linear').model
    q = free_run(model, seg)
    np.testing.assert_allclose(q, model.simulate(seg.valve, seg.q[0])[0])
    lo, hi = seg.q.min(axis=0) + 0.01, seg.q.max(axis=0) - 0.01
    clamped = free_run(model, seg, (lo, hi))
    assert np.all(clamped >= lo - 1e-12) and np.all(clamped <= hi + 1e-12)


def test_one_data_object_for_fits_and_scores(linear_ds):
    held = linear_ds.view('heldout')
    assert linear_ds.view('heldout') is held and linear_ds.view('fit') is not held  # each made once
    assert [s.name for s in held.segments] == [s.name for s in linear_ds.heldout] and held.limits is linear_ds.limits
    model = parse_spec('paper_linear').model
    ev = evaluate(model, held)  # free run and one step on the same segments
    np.testing.assert_array_equal(ev.free_run.rmse, evaluate(model, linear_ds).free_run.rmse)  # a Dataset: held out
    assert [t[0] for t in ev.traces] == [s.name for s in held.segments]
    np.testing.assert_array_equal(ev.one_step.n, held.w.sum(axis=0))
    on_fit = evaluate(model, linear_ds.view('fit'))
    assert not np.array_equal(on_fit.free_run.rmse, ev.free_run.rmse)
    a, b = fit_model('linear', linear_ds), fit_model('linear', linear_ds.view('fit'))
    assert a.model == b.model


def test_compare_side_by_side(linear_ds):
    comp = compare(linear_ds, ['paper_linear', 'linear', 'linear+delay'])
    assert [f.fitted for f in comp.fits] == [False, True, True]
    text = comp.format()
    assert 'free-run joint position' in text and 'one-step velocity' in text and 'linear+delay' in text
    d = comp.to_dict()
    assert [m['model'] for m in d['models']] == ['paper_linear', 'linear', 'linear+delay']
    boom = d['models'][1]['free_run']['boom']
    assert set(boom) == {'fit_pct', 'rmse', 'worst', 'samples'} and boom['fit_pct'] > 95
    # the delay found on linear data is zero: nothing to gain
    assert d['models'][2]['params']['delay.boom.delay_s'] == 0.0


def test_fitted_yaml_runs_the_virtual_excavator(linear_ds, tmp_path):
    from exact.hydraulics import save_model
    from exact.sim.excavator import SimConfig, VirtualExcavator

    out = fit_model('linear+delay@bucket+noise', linear_ds)
    std = out.model.params()
    # the noise effect's std is estimated from the residual (hidden: swing 0.5 mrad, others 1 mrad)
    np.testing.assert_allclose([std[f'noise.{j}.std'] for j in PAPER_COEFFS], [5e-4, 1e-3, 1e-3, 1e-3], rtol=0.2)
    path = tmp_path / 'fitted.yaml'
    save_model(out.model, path)
    assert load_model(path) == out.model
    sim = VirtualExcavator(SimConfig(plant=str(path), resolution=(8, 8)))
    q0 = np.array([0.0, 0.1, 1.6, 0.5])
    sim.reset(q0)
    valve = np.tile([9000.0, 10000.0, 7000.0, 12000.0], (20, 1))
    traj = []
    for v in valve:
        traj.append(sim.q.copy())
        sim.step(v)
    np.testing.assert_allclose(np.array(traj), out.model.simulate(valve, q0)[0], atol=1e-12)


def test_cli_fit_compare_diagnose_json_and_errors(linear_bags, tmp_path, capsys):
    yaml_path = tmp_path / 'lin.yaml'
    assert model_cli(['fit', str(linear_bags), '--model', 'linear', '-o', str(yaml_path), '--json']) == 0
    res = json.loads(capsys.readouterr().out)
    assert res['output'] == str(yaml_path) and abs(res['params']['base.boom.a'] / A[1, 0] - 1) < 0.01
    assert set(res['heldout']['free_run']) == {'swing', 'boom', 'stick', 'bucket'}
    assert model_cli(['compare', str(linear_bags), '--model', 'paper_linear', '--model', str(yaml_path)]) == 0
    text = capsys.readouterr().out
    assert 'paper_linear' in text and 'lin.yaml' in text and 'fit%' in text
    assert model_cli(['diagnose', str(linear_bags), '--model', str(yaml_path), '--json', '--only', 'delay']) == 0
    d = json.loads(capsys.readouterr().out)
    assert d['nothing_missing'] is True and d['joints']['boom']['candidates'][0]['effect'] == 'delay'
    assert set(d['joints']['boom']) >= {'metrics', 'residual', 'candidates', 'not_explained', 'verdict'}
    assert len(d['joints']['boom']['residual']['xcorr']['lags']) == 51
    assert model_cli(['fit', str(tmp_path / 'nope'), '--model', 'linear', '-o', str(tmp_path / 'x.yaml')]) == 2
    assert 'no such bag or directory' in capsys.readouterr().err
    assert model_cli(['compare', str(linear_bags), '--model', 'linear+wobble']) == 2
    assert "unknown effect 'wobble'" in capsys.readouterr().err


def test_exact_cli_has_the_model_command():
    from exact.cli import COMMANDS, build_parser

    assert COMMANDS['model'][0] == 'exact.workbench.cli'
    args = build_parser('model').parse_args(['model', 'diagnose', 'bags', '--model', 'linear'])
    assert args.model_command == 'diagnose' and args.bags == ['bags']
