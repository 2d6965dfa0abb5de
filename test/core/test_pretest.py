"""exact pretest (exact.policy.pretest): real excitation bags of a stand-in machine, the workbench's fit, the
closed loop on the fitted model (tiny policy, short episodes), the open-loop protocol, the verdict and the report."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from exact.constants import NEUTRAL
from exact.hydraulics import load_model
from exact.policy.checkpoint import save_checkpoint
from exact.policy.config import PolicyConfig
from exact.policy.eval.protocols import ClosedLoop, ClosedLoopConfig, ClosedLoopEpisode
from exact.policy.model.act import build_act
from exact.policy.normalize import Normalizer
from exact.policy.pretest.pretest import (
    MODES,
    NEAR_TOLERANCE_EXCITATION_S,
    PretestConfig,
    decide,
    excitation_advice,
    failure_mode,
    format_result,
    loose_parameters,
    loose_text,
    pretest,
    spread_text,
    spread_verdict,
)
from exact.workbench import ExcitationConfig, excite, fit_model
from exact.workbench.data import LoadOptions, load_dataset

torch.set_num_threads(1)
SMALL = dict(image_height=32, image_width=48, chunk_size=5, hidden_dim=32, num_heads=4, ff_dim=64, encoder_layers=1,
             decoder_layers=1, cvae_encoder_layers=1, backbone_base_width=8, norm_groups=4,
             backbone_blocks=(1, 1, 1, 1), dropout=0.0, valve_dead_zone=(0.22, 0.15, 0.18, 0.2),
             inference_autocast='none')


@pytest.fixture(scope='module')
def setup(tmp_path_factory):
    """A tiny reach policy and a 2 x 15 s excitation session of the worn stand-in (bags on disk)."""
    root = tmp_path_factory.mktemp('pretest')
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    cfg = PolicyConfig(**SMALL)
    norm = Normalizer.fit([rng.normal(size=(40, 4))], [NEUTRAL + 3000 * rng.normal(size=(40, 4))],
                          cfg.valve_dead_zone)
    save_checkpoint(root / 'run' / 'checkpoint.pt', build_act(cfg), norm, extra={'task': 'reach'})
    excite('worn', root / 'sysid', ExcitationConfig(episodes=2, steps=150, seed=3))
    return root


def test_decide_is_go_only_when_the_whole_interval_clears_the_threshold():
    assert decide(20, 20, 0.7)['decision'] == 'go'
    assert decide(2, 20, 0.7)['decision'] == 'no-go'
    d = decide(15, 20, 0.7)
    assert d['decision'] == 'undecided' and d['success_ci95'][0] < 0.7 < d['success_ci95'][1]


def test_pretest_fits_the_machine_runs_every_row_and_reports(setup):
    out = setup / 'out'
    cfg = PretestConfig(model='linear+delay+lag+dead_zone+saturation', episodes=2, max_steps=8, adapt=True,
                        truth='worn', threads=1)
    r = pretest(setup / 'run', [setup / 'sysid'], out, cfg, data=['bags/reach'])
    fitted = load_model(r['fitted_model'])
    widths = fitted.get_params(['dead_zone.*.width'])
    assert np.allclose(widths, [0.27, 0.20, 0.23, 0.25], atol=0.05)  # the worn machine's, from 30 s of its bags
    assert list(r['closed_loop']) == ['fitted', 'fitted_adapted', 'eq1', 'machine', 'machine_adapted']
    for row in r['closed_loop'].values():
        assert row['episodes'] == 2 and sum(row['failure_modes'].values()) == 2
        assert set(row['failure_modes']) <= set(MODES)
        assert row['decision'] == decide(row['successes'], 2, 0.7)['decision']
        assert all(e['steps'] <= 8 for e in row['episodes_detail'])
        done = [e['done_step'] for e in row['episodes_detail'] if e['done_step'] is not None]
        assert all(e['success'] == (e['done_step'] is not None) for e in row['episodes_detail'])
        assert row['mean_done_step'] is None if not done else row['mean_done_step'] == pytest.approx(np.mean(done))
    assert r['closed_loop']['fitted_adapted']['decoding']['machine_dead_zone']['boom'] == pytest.approx(0.2, abs=0.06)
    assert r['verdict']['decision'] == r['closed_loop']['fitted']['decision'] and 'adapted' in r['verdict']
    assert set(r['open_loop']) == {'paper_eq1', 'fitted'}
    assert r['open_loop']['paper_eq1']['episode'] == r['open_loop']['fitted']['episode']
    assert r['excitation_s'] == pytest.approx(30.0, abs=0.5)
    for step in ('load_policy', 'load_bags', 'fit', 'fit_eq1', 'open_loop', 'closed_loop_fitted', 'report'):
        assert r['steps_s'][step] >= 0.0
    assert json.loads((out / 'pretest.json').read_text())['verdict'] == r['verdict']
    page = (out / 'report.html').read_text()
    assert 'data:image/png;base64,' in page  # self-contained: figures embedded, nothing fetched
    assert 'src="http' not in page and '<link' not in page and '<script' not in page
    assert r['verdict']['decision'].upper() in page
    text = format_result(r)
    assert 'DECISION' in text and 'fitted_adapted' in text and 'done at' in text
    assert 'steps to the task done' in page
    near = r['verdict']['near_tolerance']
    assert near == {**r['closed_loop']['fitted']['near_tolerance'], 'decisions': near['decisions']}
    assert r['verdict']['fragile'] == (len(near['decisions']) > 1)
    assert ('NEAR THE TOLERANCE' in text) == (near['episodes'] > 0) == ('Near the tolerance' in page)
    # 30 s of excitation: an episode near a tolerance asks for more, in the text and on the page
    assert ('MORE EXCITATION' in text) == (near['episodes'] > 0) == ('More excitation' in page)


def test_more_excitation_is_asked_only_for_episodes_near_a_tolerance_on_a_short_excitation():
    def result(near_episodes: int, seconds: float) -> dict:
        near = {'band': 0.1, 'episodes': near_episodes, 'successes': 0, 'failures': near_episodes,
                'count_range': [0, near_episodes], 'decisions': ['no-go']}
        return {'verdict': {'near_tolerance': near}, 'excitation_s': seconds}

    advice = excitation_advice(result(2, 120.0))
    assert f'{NEAR_TOLERANCE_EXCITATION_S:.0f} s' in advice and 'had 120 s' in advice
    assert excitation_advice(result(2, NEAR_TOLERANCE_EXCITATION_S)) == ''
    assert excitation_advice(result(0, 120.0)) == ''
    assert excitation_advice(result(2, float('nan'))) == ''  # seconds unknown: no advice on a number not measured


def test_the_jackknife_models_carry_the_fits_uncertainty_into_the_prediction(setup, tmp_path):
    spec = 'linear+dead_zone'
    cfg = PretestConfig(model=spec, episodes=1, max_steps=5, eq1=False, threads=1, spread=True, holdout=0.0)
    r = pretest(setup / 'run', [setup / 'sysid'], tmp_path / 'spread', cfg)
    assert list(r['closed_loop']) == ['fitted', 'spread_0', 'spread_1']
    ms = r['verdict']['model_spread']
    bags = sorted(p.name for p in (setup / 'sysid').iterdir() if (p / 'metadata.yaml').is_file())
    assert ms['models'] == 2 and ms['without'] == bags
    assert ms['counts'] == [r['closed_loop'][k]['successes'] for k in ('fitted', 'spread_0', 'spread_1')]
    assert ms['fragile'] == (len(ms['decisions']) > 1) and 'MODEL UNCERTAINTY' in format_result(r)
    assert 'Model uncertainty' in Path(r['files']['report']).read_text()
    full = load_model(r['fitted_model'])
    names = full.param_names()
    jk = np.array([load_model(m['file']).get_params(names) for m in r['spread_models']])
    lo, hi = full.param_bounds(names)
    free = np.all((jk > lo) & (jk < hi), axis=0)  # 15 s episodes alone: a dead zone may be clipped onto 0
    assert free.sum() >= 8 and np.all(jk >= lo) and np.all(jk <= hi)
    # the jackknife models average to the fitted one, and (two episodes: each refit is the fit of the other one
    # alone) they differ by what the two episodes' own fits differ by: each refit left its episode out
    assert np.allclose(np.mean(jk, axis=0)[free], full.get_params(names)[free], rtol=1e-9, atol=1e-15)
    alone = np.array([fit_model(spec, load_dataset(setup / 'sysid' / b, LoadOptions(holdout=0.0))).model.get_params(
        names) for b in bags])
    assert np.allclose((jk[0] - jk[1])[free], (alone[1] - alone[0])[free], rtol=1e-6, atol=1e-12)
    assert np.all(np.abs(jk[0] - jk[1])[free] > 1e-6 * np.abs(full.get_params(names))[free])
    # each parameter's jackknife standard error: with two episodes, half the two refits' difference
    std = np.array([r['parameters'][n]['std'] for n in names])
    assert np.allclose(std[free], np.abs(jk[0] - jk[1])[free] / 2, rtol=1e-9)
    assert 'jackknife standard errors' in Path(r['files']['report']).read_text()
    # the default hold-out leaves one fit episode of two: no jackknife, said before any closed loop runs
    with pytest.raises(ValueError, match='spread: the jackknife needs at least 2 fit episodes'):
        pretest(setup / 'run', [setup / 'sysid'], tmp_path / 'one', PretestConfig(model=spec, spread=True))


def test_the_spread_verdict_flags_decisions_the_models_disagree_on():
    closed = {'fitted': {'successes': 16, 'episodes': 20}, 'spread_0': {'successes': 20},
              'spread_1': {'successes': 5}}
    spread = [{'without': 'a'}, {'without': 'b'}]
    v = spread_verdict(closed, spread, 0.7)
    assert v['counts'] == [16, 20, 5] and v['count_range'] == [5, 20] and v['fragile']
    assert v['decisions'] == ['go', 'no-go', 'undecided']
    text = spread_text({'episodes': 20, 'model_spread': v})
    assert '20, 5 of 20 (fitted: 16), range 5-20' in text and 'could be go or no-go or undecided' in text
    firm = spread_verdict({**closed, 'spread_1': {'successes': 19}, 'fitted': {'successes': 20, 'episodes': 20}},
                          spread, 0.5)
    assert not firm['fragile'] and 'every one go' in spread_text({'episodes': 20, 'model_spread': firm})
    assert spread_verdict(closed, [], 0.7) == {} and spread_text({'episodes': 20}) == ''


def test_skipped_rows_are_not_run(setup):
    from exact.policy.eval.evaluate import load_policy
    from exact.policy.pretest.pretest import closed_loop_rows

    policy = load_policy(setup / 'run')
    model = 'params/plants/worn.yaml'
    cfg = PretestConfig(adapt=True, truth='worn', skip_rows=('machine', 'eq1'))
    rows = closed_loop_rows(policy, Path(model), Path(model), cfg)
    assert [r.name for r, _ in rows] == ['fitted', 'fitted_adapted', 'machine_adapted']
    assert [plant for _, plant in rows] == [model, model, 'worn']


def test_an_execution_spec_runs_in_every_row_and_a_bad_one_is_named(setup):
    from exact.policy.eval.evaluate import load_policy
    from exact.policy.pretest.pretest import closed_loop_rows

    policy = load_policy(setup / 'run')
    model = Path('params/plants/worn.yaml')
    rows = closed_loop_rows(policy, model, model, PretestConfig(adapt=True, truth='worn', execution='ensemble:m=0.01'))
    assert {r.execution.spec for r, _ in rows} == {'ensemble:m=0.01'} and len(rows) == 5
    default = closed_loop_rows(policy, model, model, PretestConfig(truth='worn'))
    assert {r.execution.kind for r, _ in default} == {'config'}  # the checkpoint's own
    with pytest.raises(ValueError, match="execution 'ensemble:q=1'"):
        PretestConfig(execution='ensemble:q=1')


def test_the_command_line_names_bad_input(setup, tmp_path):
    cmd = [sys.executable, '-m', 'exact', 'pretest', '--policy', str(setup / 'run'), '--bags', str(tmp_path / 'none'),
           '-o', str(tmp_path / 'o'), '--no-progress']
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 1 and 'exact pretest:' in res.stderr and 'none' in res.stderr
    cmd[cmd.index('--bags') + 1] = str(setup / 'sysid')
    res = subprocess.run([*cmd, '--episodes', '0'], capture_output=True, text=True, timeout=300)
    assert res.returncode == 1 and 'episodes' in res.stderr
    res = subprocess.run([*cmd, '--spread', '--model', 'linear'], capture_output=True, text=True, timeout=300)
    assert res.returncode == 1 and 'spread: the jackknife needs at least 2 fit episodes' in res.stderr


def test_failure_modes_tell_overshoot_stall_and_step_limit_apart():
    loop = ClosedLoop('reach', ClosedLoopConfig(episodes=1), ('camera',), 'valve', (32, 48))
    loop.start(0)
    cone, terrain = loop.sim.terrain.cone, loop.sim.terrain
    target = np.array([cone.x, cone.y, terrain.cone_base_z + cone.height])
    far = target + np.array([2.0, 0.0, 1.0])

    def episode(tips, success=False, reason='still'):
        return ClosedLoopEpisode(0, 0, np.zeros(4), success, len(tips) - 1, reason, 1.0, 0.0, '', np.array(tips),
                                 np.zeros((1, 4)), np.zeros((1, 4)), np.zeros(1))

    assert failure_mode('reach', episode([far, target], success=True), loop) == 'success'
    assert failure_mode('reach', episode([far, target + 0.1, far]), loop) == 'overshot'
    assert failure_mode('reach', episode([far, far + 0.5]), loop) == 'stalled'
    assert failure_mode('reach', episode([far, far], reason='step_limit'), loop) == 'step_limit'


def test_margins_are_the_binding_criterions_slack_and_their_sign_is_success():
    from exact.operators.criteria import margin

    assert margin('reach', 0.27, 0.0) == pytest.approx(0.1) and margin('reach', 0.33, 0.0) == pytest.approx(-0.1)
    assert margin('dig_dump', float('nan'), 0.55) == pytest.approx(0.1)
    assert margin('dig_dump', float('nan'), 1.1, cycles=2) == pytest.approx(0.1)
    # dig_dump_return: the smaller slack binds (a full bucket does not make up for a tip short of the return pose)
    assert margin('dig_dump_return', 0.31, 1.0) == pytest.approx(-1 / 30)
    assert margin('dig_dump_return', 0.0, 0.45) == pytest.approx(-0.1)
    assert margin('reach', 0.3, 0.0) == 0.0  # on the tolerance: a success (<=), margin 0
    with pytest.raises(ValueError, match='unknown task'):
        margin('dig', 0.1, 1.0)


def test_episodes_near_a_tolerance_give_the_count_range_and_flag_a_fragile_decision():
    """The worn machine's first 10 dig_dump_return starts: the fitted model predicted return errors of 0.26-0.31 m
    for the 0.3 m tolerance, 6/10 inside; the machine did 9/10. The pretest says the count was fragile."""
    from exact.policy.eval.evaluate import closed_loop_metrics
    from exact.policy.pretest.pretest import fragility, fragility_text

    errors = [0.2927, 0.3108, 0.2810, 0.3104, 0.3080, 0.2591, 0.3076, 0.2659, 0.2702, 0.2783]

    def episode(err, dumped=1.0):
        from exact.operators.criteria import margin

        ok = err <= 0.3 and dumped >= 0.5
        return ClosedLoopEpisode(0, 0, np.zeros(4), ok, 400, 'still', err, dumped, '', np.zeros((2, 3)),
                                 np.zeros((1, 4)), np.zeros((1, 4)), np.zeros(1),
                                 margin=margin('dig_dump_return', err, dumped))

    m = closed_loop_metrics([episode(e) for e in errors], [])
    near = m['near_tolerance']
    assert m['successes'] == 6 and near['band'] == 0.1
    # within 0.03 m of 0.3 m: all but 0.2591 and 0.2659
    assert (near['episodes'], near['successes'], near['failures']) == (8, 4, 4)
    assert near['count_range'] == [2, 10]
    assert [d['margin'] for d in m['episodes_detail']][1] == pytest.approx(-0.0108 / 0.3)
    row = {**m, **decide(6, 10, 0.7)}
    f = fragility(row, 0.7)
    assert f['fragile'] and f['near_tolerance']['decisions'] == ['go', 'no-go', 'undecided']
    text = fragility_text({**row, **f})
    assert '8 of 10 predicted episodes ended within 10 % of a tolerance (4 inside, 4 outside)' in text
    assert 'anywhere in 2-10' in text and 'could be go or no-go or undecided' in text
    # far from every tolerance: nothing near, not fragile, no sentence
    firm = closed_loop_metrics([episode(0.1) for _ in range(10)], [])
    f = fragility({**firm, **decide(10, 10, 0.7)}, 0.7)
    assert firm['near_tolerance']['count_range'] == [10, 10] and not f['fragile']
    assert fragility_text({**firm, **decide(10, 10, 0.7), **f}) == ''


def test_the_campaign_table_pairs_each_prediction_with_the_machine_and_ranks_them(tmp_path):
    """tools/pretest_campaign.py --collect: a row per machine x variant x decoding, gaps in points, Spearman."""
    campaign = _campaign_module()
    rows = [{'machine': m, 'excitation_s': 120.0, 'machine_success': t, 'fitted_success': f, 'eq1_success': e,
             'machine_adapted_success': ta, 'fitted_adapted_success': fa, 'decision': 'go',
             'open_loop_passes': {'paper_eq1': False, 'fitted': False}, 'steps_s': {'fit': 1.0}}
            for m, t, f, e, ta, fa in (('worn', [0, 20], [1, 20], [20, 20], [19, 20], [20, 20]),
                                       ('new', [18, 20], [20, 20], [20, 20], [20, 20], [20, 20]))]
    (tmp_path / 'a').mkdir()
    (tmp_path / 'a' / 'campaign.json').write_text(json.dumps(rows))
    got = campaign.collect([f'ship={tmp_path / "a"}'])
    assert [(r['machine'], r['decoding']) for r in got] == [('worn', 'as trained'), ('worn', 'decoded'),
                                                            ('new', 'as trained'), ('new', 'decoded')]
    assert got[1]['eq1'] is None and got[0]['open_loop'] is False
    text = campaign.collect_markdown(got)
    assert '| worn | ship | as trained | 0/20 (0 %) | 1/20 (5 %) | +5 | 20/20 (100 %) | +100 | fail |' in text
    assert 'fitted model: 4 rows, 4 within 10 points of the machine, largest gap 10 points' in text
    assert 'Eq. 1 fit: 2 rows, 1 within 10 points of the machine, largest gap 100 points, rank correlation ' \
        'undefined (the same value in every row)' in text  # Eq. 1 predicts 20/20 on both
    with pytest.raises(SystemExit, match='VARIANT=DIR'):
        campaign.collect([str(tmp_path / 'a')])
    # --reuse: the machine's and Eq. 1's rows of the same machine, excitation and number of starts only
    assert campaign.reused([str(tmp_path / 'a')], 'worn', 120.0, 20) == {'machine_success': [0, 20],
                                                                         'eq1_success': [20, 20]}
    assert campaign.reused([str(tmp_path / 'a')], 'worn', 120.0, 50) == {}
    assert campaign.reused([str(tmp_path / 'a')], 'worn', 60.0, 20) == {}
    with pytest.raises(ValueError, match="skip_rows: \\['fitted'\\] not among"):
        PretestConfig(skip_rows=('fitted',))


def _campaign_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location('campaign', Path(__file__).resolve().parents[2]
                                                  / 'tools/pretest_campaign.py')
    campaign = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(campaign)
    return campaign


def test_chunks_run_by_hand_collect_into_the_campaign_table_each_start_once(tmp_path):
    """--collect-chunks: exact eval / exact pretest chunk folders -> one row per policy x variant x decoding x
    machine; overlapping chunks count a start once; paired starts compared; a bad folder is named."""
    campaign = _campaign_module()

    def eps(seeds, ok):
        return [{'seed': s, 'success': s in ok} for s in seeds]

    def machine(name, seeds, ok):
        (tmp_path / 'c' / name).mkdir(parents=True)
        (tmp_path / 'c' / name / 'eval_metrics.json').write_text(json.dumps(
            {'closed_loop': {'rows': {'act': {'episodes_detail': eps(seeds, ok)}}}}))

    def predicted(name, rows, open_loop=None):
        (tmp_path / 'c' / name).mkdir(parents=True)
        (tmp_path / 'c' / name / 'pretest.json').write_text(json.dumps(
            {'closed_loop': {k: {'episodes_detail': v} for k, v in rows.items()}, 'open_loop': open_loop or {}}))

    machine('final_machine_cold_1000000', range(5), {0, 1})
    machine('final_machine_cold_1000005', range(5, 10), {5})
    machine('decoded_machine_cold_1000000', range(5), {0, 1, 2, 3, 4})
    predicted('decoded_eq1_pretest_cold_1000000', {'fitted': eps(range(5), {0}), 'eq1': eps(range(5), set(range(5))),
                                                   'fitted_adapted': eps(range(5), {0, 1, 2, 3})},
              {'fitted': {'passes': False}})
    predicted('final_pretest_cold_1000000', {'fitted': eps(range(3), {0})})  # the same starts again: once
    machine('single_machine_heavy_bucket_1000000', range(4), {0, 1, 2, 3})
    machine('single-decoded_machine_worn_1000000', range(5), {0, 2})  # a variant decoded for the fitted model
    predicted('single-decoded_pretest_worn_1000000', {'fitted': eps(range(5), set()),
                                                      'fitted_adapted': eps(range(5), {0, 2, 3})})
    rows = campaign.collect_chunks([f'p={tmp_path / "c"}'])
    got = {(r['machine'], r['variant'], r['decoding']): r for r in rows}
    assert set(got) == {('cold', 'p final', 'as trained'), ('cold', 'p final', 'decoded'),
                        ('heavy_bucket', 'p single', 'as trained'), ('worn', 'p single', 'decoded')}
    single = got[('worn', 'p single', 'decoded')]
    assert single['truth'] == [2, 5] and single['fitted'] == [3, 5] and single['agree'] == [4, 5]
    trained = got[('cold', 'p final', 'as trained')]
    assert trained['truth'] == [3, 10] and trained['fitted'] == [1, 5] and trained['eq1'] == [5, 5]
    assert trained['agree'] == [4, 5] and trained['open_loop'] is False  # start 1 succeeds on the machine only
    decoded = got[('cold', 'p final', 'decoded')]
    assert decoded['truth'] == [5, 5] and decoded['fitted'] == [4, 5] and decoded['eq1'] is None
    assert decoded['agree'] == [4, 5] and decoded['open_loop'] is None
    assert got[('heavy_bucket', 'p single', 'as trained')]['fitted'] is None
    text = campaign.collect_markdown(rows)
    assert '| cold | p final | as trained | 3/10 (30 %) | 1/5 (20 %) | -10 | 5/5 (100 %) | +70 | fail | 4/5 |' in text
    (tmp_path / 'c' / 'stray').mkdir()
    with pytest.raises(SystemExit, match='stray: expected VARIANT'):
        campaign.collect_chunks([f'p={tmp_path / "c"}'])
    (tmp_path / 'c' / 'stray').rename(tmp_path / 'c' / 'single-adapted_machine_worn_1000005')
    with pytest.raises(SystemExit, match="variant 'single-adapted': expected VARIANT or VARIANT-decoded"):
        campaign.collect_chunks([f'p={tmp_path / "c"}'])
    with pytest.raises(SystemExit, match='POLICY=DIR'):
        campaign.collect_chunks([str(tmp_path / 'c')])


def test_a_joint_target_policy_gets_one_open_loop_row_without_a_valve_model(setup, tmp_path):
    """The paper's open-loop protocol follows joint targets as given: no valve model enters, so a joint policy
    (dig_dump_return) gets one 'targets' row, not two identical ones labelled Eq. 1 and fitted."""
    torch.manual_seed(1)
    rng = np.random.default_rng(1)
    cfg = PolicyConfig(**{**SMALL, 'action_mode': 'joint', 'valve_dead_zone': None})
    norm = Normalizer.fit([rng.normal(size=(40, 4))], [rng.normal(size=(40, 4))])
    save_checkpoint(tmp_path / 'run' / 'checkpoint.pt', build_act(cfg), norm, extra={'task': 'dig_dump_return'})
    cfg_p = PretestConfig(model='linear+dead_zone', episodes=1, max_steps=4, eq1=False, threads=1,
                          execution='ensemble:m=0.01')
    r = pretest(tmp_path / 'run', [setup / 'sysid'], tmp_path / 'out', cfg_p, data=['bags/dig_dump_return'])
    assert list(r['open_loop']) == ['targets'] and r['open_loop']['targets']['valve_model'] is None
    assert r['config']['execution'] == 'ensemble:m=0.01' and r['closed_loop']['fitted']['episodes'] == 1
    assert 'joint targets followed as given' in (tmp_path / 'out' / 'report.html').read_text()


def test_loose_parameters_are_the_ones_the_jackknife_moves_by_their_own_size():
    """Campaign 15's 120 s fit of `new`: the swing never saturated in two of the fit episodes, and its top speed
    came out 0.97 +- 1.3 rad/s; a payload gain near zero with a large relative error on a wide range is no news."""
    params = {'saturation.swing.max_speed': {'value': 0.9725, 'std': 1.31, 'bounds': [0.001, 20.0]},
              'saturation.boom.max_speed': {'value': 0.5942, 'std': 0.0058, 'bounds': [0.001, 20.0]},
              'payload.swing.k_neg': {'value': -0.00054, 'std': 0.0207, 'bounds': [-1.0, 10.0]},
              'base.swing.b': {'value': 0.12, 'std': 0.09, 'bounds': [None, None]},  # unbounded (inf in JSON)
              'asymmetry.swing.gain_neg': {'value': 1.0, 'std': 0.0, 'bounds': [0.0, 5.0]}}
    assert loose_parameters(params) == ['saturation.swing.max_speed', 'base.swing.b']
    text = loose_text({'parameters': params})
    assert text.startswith('saturation.swing.max_speed 0.973 +- 1.3, base.swing.b 0.12 +- 0.09')
    assert 'payload' not in text
    assert loose_text({'parameters': {k: params[k] for k in ('saturation.boom.max_speed',)}}) == ''
    assert loose_text({}) == ''  # no --spread: nothing said
    # the spread sentence names the steps to the task done on each model: the count can hold while the time does not
    closed = {'fitted': {'successes': 5, 'episodes': 5, 'mean_done_step': 191.4},
              'spread_0': {'successes': 5, 'mean_done_step': 194.8}, 'spread_1': {'successes': 5, 'mean_done_step':
                                                                                    792.6}}
    v = spread_verdict(closed, [{'without': 'a'}, {'without': 'b'}], 0.7)
    assert v['done_steps'] == [191.4, 194.8, 792.6]
    assert 'steps to the task done 195, 793 (fitted: 191)' in spread_text({'episodes': 5, 'model_spread': v})


def test_campaign_chunks_merge_into_one_row_per_machine_that_collect_reads(tmp_path):
    """tools/merge_campaigns.py: chunks of starts summed per machine and excitation, a bad file named."""
    import importlib.util

    spec = importlib.util.spec_from_file_location('merge_campaigns', Path(__file__).resolve().parents[2]
                                                  / 'tools/merge_campaigns.py')
    merger = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(merger)
    for name, ok, fit in (('a', 17, 17), ('b', 21, 20)):
        (tmp_path / name).mkdir()
        (tmp_path / name / 'campaign.json').write_text(json.dumps([{
            'machine': 'leaky_boom', 'excitation_s': 120.0, 'machine_success': [ok, 25], 'fitted_success': [fit, 25],
            'decision': 'undecided', 'open_loop_passes': {'paper_eq1': False, 'fitted': True},
            'steps_s': {'fit': 1.0}}]))
    rows = merger.merge([tmp_path / 'a' / 'campaign.json', tmp_path / 'b' / 'campaign.json'], ['machine', 'fitted'])
    assert len(rows) == 1 and rows[0]['machine_success'] == [38, 50] and rows[0]['fitted_success'] == [37, 50]
    assert rows[0]['decision'] == 'undecided / undecided' and len(rows[0]['merged_from']) == 2
    (tmp_path / 'm').mkdir()
    (tmp_path / 'm' / 'campaign.json').write_text(json.dumps(rows))
    got = _campaign_module().collect([f'x={tmp_path / "m"}'])
    assert got[0]['truth'] == [38, 50] and got[0]['fitted'] == [37, 50] and got[0]['open_loop'] is True
    with pytest.raises(SystemExit, match='nothing.json'):
        merger.merge([tmp_path / 'nothing.json'], ['machine'])
