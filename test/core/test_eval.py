"""``exact eval``: the paper's offline protocol (Eq. 1 integration from the bag's first joints), the closed loop with
the scripted operators' criteria, baselines, the report in a real browser, ``--json`` and clear errors.

Tiny everything: two reach bags rendered at 24x32 by the simulator, untrained 32x32 policies, short closed loops.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from exact import cli
from exact.constants import NEUTRAL
from exact.data import bagio, schema
from exact.hydraulics import PAPER_COEFFS
from exact.machine.params import load_excavator
from exact.operators import criteria
from exact.operators.tasks import ScriptedOperator
from exact.policy.checkpoint import save_checkpoint
from exact.policy.config import PolicyConfig
from exact.policy.eval.evaluate import EvalError, evaluate
from exact.policy.eval.protocols import ClosedLoop, ClosedLoopConfig, offline_protocol
from exact.policy.inference import PolicyRunner
from exact.policy.model.act import build_act
from exact.policy.normalize import Normalizer
from exact.policy.training.dataset import load_episode_arrays

torch.set_num_threads(1)

CL_EPISODES, CL_STEPS = 2, 25


def tiny_config(**changes) -> PolicyConfig:
    base = dict(image_height=32, image_width=32, chunk_size=6, hidden_dim=32, num_heads=4, ff_dim=64,
                encoder_layers=1, decoder_layers=1, cvae_encoder_layers=1, backbone_base_width=8, norm_groups=4,
                backbone_blocks=(1, 1, 1, 1), dropout=0.0)
    base.update(changes)
    return PolicyConfig(**base)


def make_checkpoint(path, config: PolicyConfig, normalizer: Normalizer, task: str | None = 'reach',
                    zero_head: bool = False, **extra):
    torch.manual_seed(0)
    model = build_act(config)
    if zero_head:  # the model then always predicts the normaliser's action mean
        with torch.no_grad():
            model.action_head.weight.zero_()
            model.action_head.bias.zero_()
    info = {'task': task, **extra} if task else dict(extra)
    return save_checkpoint(path, model, normalizer, extra=info, revision='test')


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    from exact.sim.generate import generate

    root = tmp_path_factory.mktemp('bags') / 'reach'
    generate('reach', 2, root, resolution=(24, 32), seed=0, lidar_beams=(32, 256), progress=False)
    return root


@pytest.fixture(scope='module')
def normalizer(bags):
    eps = bagio.load_episodes(bags, topics=[schema.JOINT_STATES, schema.VALVE_CMD])
    return Normalizer.fit([e.joints for e in eps], [e.valve for e in eps])


@pytest.fixture(scope='module')
def checkpoints(tmp_path_factory, normalizer):
    root = tmp_path_factory.mktemp('ckpt')
    split = {'train_episodes': ['episode_000'], 'val_episode': 'episode_001'}
    return {'act': make_checkpoint(root / 'act' / 'checkpoint.pt', tiny_config(), normalizer, **split),
            'chunk1': make_checkpoint(root / 'chunk1.pt', tiny_config(chunk_size=1), normalizer, **split),
            'dig': make_checkpoint(root / 'dig.pt', tiny_config(image_streams=('camera', 'dig', 'dump')), normalizer,
                                   task='dig_dump'),
            'notask': make_checkpoint(root / 'notask.pt', tiny_config(), normalizer, task=None)}


@pytest.fixture(scope='module')
def result(bags, checkpoints, tmp_path_factory):
    out = tmp_path_factory.mktemp('eval')
    metrics = evaluate(checkpoints['act'].parent, bags, out_dir=out, episodes=CL_EPISODES, max_steps=CL_STEPS,
                       lidar_beams=(32, 256), baselines=True, baseline_chunk1=checkpoints['chunk1'],
                       operator_reference=False, threads=1)
    return out, metrics


def _finite(value) -> bool:
    return value is not None and math.isfinite(value)


def test_offline_protocol_gives_finite_metrics_and_files(result):
    out, m = result
    assert m['task'] == 'reach' and m['held_out_episode'] == 'episode_001' and not m['held_out_seen_in_training']
    assert m['checkpoint'].endswith('act/checkpoint.pt') and m['valve_model'].endswith('paper_linear.yaml')
    names = [r['name'] for r in m['rows']]
    assert names == ['act', 'act_no_ensembling', 'bc_chunk1', 'act_horizon_h2']
    for name in names:
        off = m['offline'][name]
        assert off['steps'] > 100
        for key in ('action_l1_normalised', 'joint_rmse_mean_rad', 'tip_error_mean_m', 'hf_tracking_error_mean',
                    'hf_spectral_error_mean', 'reference_joint_rmse_mean_rad'):
            assert _finite(off[key]), (name, key)
        assert all(_finite(v) for v in off['action_l1'].values()) and set(off['action_l1']) == set(m['joints'])
    # the executions query the model as designed: every step, every chunk, every 2 steps
    steps = m['offline']['act']['steps']
    assert m['offline']['act']['queries'] == steps
    assert m['offline']['act_no_ensembling']['queries'] == math.ceil(steps / 6)
    assert m['offline']['act_horizon_h2']['queries'] == math.ceil(steps / 2)
    change = m['hf_change']['rows']['act_horizon_h2']
    assert change['act_offline_hf_spectral_error'] == m['offline']['act']['hf_spectral_error_mean']
    for name in ('actions_offline', 'joints_offline', 'trajectory_offline', 'trajectory_closed_loop', 'spectra',
                 'baselines', 'report'):
        assert (out / m['files'][name].split('/')[-1]).stat().st_size > 1000, name
    assert json.loads((out / 'eval_metrics.json').read_text()) == m


def test_closed_loop_rows_report_success_flags_and_ends(result):
    _, m = result
    cl = m['closed_loop']
    assert cl['config']['seed_base'] == 1_000_000 and cl['render_resolution'] == [24, 32]
    assert cl['start_states']['training_starts_compared'] == 1
    assert cl['start_states']['min_joint_distance_to_training_start_rad'] > 0
    for name in ('act', 'act_no_ensembling', 'bc_chunk1', 'act_horizon_h2'):
        row = cl['rows'][name]
        assert row['episodes'] == CL_EPISODES and 0 <= row['successes'] <= CL_EPISODES
        assert sum(row['reasons'].values()) == CL_EPISODES
        for ep in row['episodes_detail']:
            assert isinstance(ep['success'], bool) and 1 <= ep['steps'] <= CL_STEPS
            assert ep['reason'] in ('still', 'step_limit') and 'cone top' in ep['detail']
            assert ep['success'] == (ep['tip_error_m'] <= criteria.REACH_TOLERANCE)
        assert [e['seed'] for e in row['episodes_detail']] == [1_000_000, 1_000_001]
    # every row starts from the same states
    starts = {tuple(np.round(e['start_joints'], 9)) for r in cl['rows'].values() for e in r['episodes_detail']}
    assert len(starts) == CL_EPISODES


def test_integrated_joints_start_at_the_bag_and_follow_eq1(bags, normalizer, tmp_path):
    valve = np.array([NEUTRAL + 900.0, NEUTRAL - 700.0, NEUTRAL + 500.0, NEUTRAL - 300.0])
    const = Normalizer(normalizer.state_mean, normalizer.state_std, valve, np.full(4, 1000.0))
    path = make_checkpoint(tmp_path / 'const.pt', tiny_config(), const, zero_head=True)
    runner = PolicyRunner.from_checkpoint(path, resize=True)
    arrays = load_episode_arrays(bags / 'episode_001', runner.config)
    n = 40
    from exact.hydraulics import load_plant

    res = offline_protocol(runner, arrays.joints[:n], arrays.actions[:n], arrays.images[:n], arrays.streams, 'valve',
                           load_plant('paper_linear'), load_excavator(), 0.1)
    assert np.allclose(res.actions, valve)  # ensembled constant chunks
    assert np.array_equal(res.joints[0], arrays.joints[0])
    # Eq. 1 by hand, unit rad per 0.1 s step: q_t = q_0 + t * (a V + b)
    per_step = np.array([a * v + b for (a, b), v in zip(PAPER_COEFFS.values(), valve)])
    manual = arrays.joints[0] + np.arange(n)[:, None] * per_step
    assert np.allclose(res.joints, manual, atol=1e-12)
    assert not np.allclose(res.joints, res.reference_joints)  # the recorded actions differ from the constant


def test_joint_targets_become_the_next_joint_positions(normalizer, tmp_path):
    target = np.array([0.2, -0.3, 1.4, 0.5])
    const = Normalizer(normalizer.state_mean, normalizer.state_std, target, np.full(4, 0.1))
    path = make_checkpoint(tmp_path / 'joint.pt', tiny_config(action_mode='joint'), const, zero_head=True)
    runner = PolicyRunner.from_checkpoint(path)
    steps = 12
    joints = np.tile([0.0, -0.5, 1.2, 0.3], (steps, 1))
    images = np.zeros((steps, 1, 32, 32, 3), dtype=np.uint8)
    res = offline_protocol(runner, joints, np.zeros((steps, 4)), images, ('camera',), 'joint', None, load_excavator())
    assert np.array_equal(res.joints[0], joints[0]) and np.allclose(res.joints[1:], target)
    machine = load_excavator()  # the recorded targets (0 rad) become the next joints, clipped to the joint limits
    assert np.array_equal(res.reference_joints[1:], np.tile(np.clip(0.0, machine.joint_min, machine.joint_max),
                                                           (steps - 1, 1)))


class OperatorRunner:
    """The scripted reach operator behind the runner interface (it reads the simulator it drives)."""

    def __init__(self, loop: ClosedLoop):
        self.loop = loop
        self.operator = ScriptedOperator('reach', loop.sim)

    def reset(self) -> None:
        self.operator.reset(np.random.default_rng(7))

    def step(self, joints, images):
        assert set(images) == {'camera'} and images['camera'].shape == (24, 32, 3)
        return self.operator.act(joints)['valve'], None


class NeutralRunner:
    def reset(self) -> None:
        pass

    def step(self, joints, images):
        return np.full(4, float(NEUTRAL)), None


def test_closed_loop_success_comes_from_the_task_criteria():
    loop = ClosedLoop('reach', ClosedLoopConfig(episodes=1, lidar_beams=(32, 256), jpeg_quality=0), ('camera',),
                      'valve', (24, 32))
    good = loop.run_episode(OperatorRunner(loop), 0)
    assert good.success and good.reason == 'still' and good.steps < loop.max_steps
    again = criteria.evaluate('reach', loop.sim, good.tips[0], good.steps)
    assert again.success and again.tip_error == pytest.approx(good.tip_error)
    assert np.allclose(good.tips[-1], loop.sim.tip()) and len(good.tips) == good.steps + 1
    # done_step: the first step from which the tip stayed within the tolerance of the cone top to the end
    cone = loop.sim.terrain.cone
    target = np.array([cone.x, cone.y, loop.sim.terrain.cone_base_z + cone.height])
    inside = np.linalg.norm(good.tips[1:] - target, axis=1) <= criteria.REACH_TOLERANCE
    first = good.steps - int(np.argmin(inside[::-1])) + 1 if not inside.all() else 1
    assert inside[-1] and good.done_step == first and 1 < good.done_step < good.steps
    assert not inside[good.done_step - 2]  # the step before it was outside
    idle = ClosedLoop('reach', ClosedLoopConfig(episodes=1, max_steps=15, jpeg_quality=0), ('camera',), 'valve',
                      (24, 32)).run_episode(NeutralRunner(), 0)
    assert not idle.success and idle.reason == 'step_limit' and idle.steps == 15  # never moved: no early end
    assert idle.done_step is None and idle.summary()['done_step'] is None
    assert np.allclose(idle.start_joints, good.start_joints)  # the same seed, the same start state


def test_report_opens_in_a_browser_without_errors(result):
    from browser import open_page

    _, m = result
    page = open_page(m['files']['report'])
    assert not page.console_errors and not page.page_errors and not page.failed_requests
    assert page.images >= 6 and page.images_loaded == page.images
    assert 'reach' in page.title and 'Comparison' in page.text and 'BC, chunk 1' in page.text


def test_cli_json_prints_valid_json(bags, checkpoints, tmp_path, capsys):
    rc = cli.main(['eval', '--checkpoint', str(checkpoints['act']), '--data', str(bags), '--episodes', '0',
                   '--out', str(tmp_path), '--json', '--threads', '1', '--no-progress'])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data['format'] == 'exact-eval-1' and [r['name'] for r in data['rows']] == ['act']
    assert data['closed_loop']['rows'] == {} and (tmp_path / 'report.html').is_file()


def test_wrong_checkpoint_for_the_data_gives_a_clear_error(bags, checkpoints, tmp_path, capsys):
    with pytest.raises(EvalError, match=r"streams \['camera', 'dig', 'dump'\].*/elevation/dig.*topic missing"):
        evaluate(checkpoints['dig'], bags, out_dir=tmp_path, episodes=0, report=False)
    rc = cli.main(['eval', '--checkpoint', str(checkpoints['dig']), '--data', str(bags), '--episodes', '0',
                   '--out', str(tmp_path), '--no-progress'])
    err = capsys.readouterr().err
    assert rc == 1 and 'dig.pt' in err and 'episode_001' in err and '/elevation/dig' in err
    with pytest.raises(EvalError, match="trained for task 'reach', not 'dig_dump'"):
        evaluate(checkpoints['act'], bags, task='dig_dump', episodes=0, report=False)
    with pytest.raises(EvalError, match='records no task'):
        evaluate(checkpoints['notask'], bags, episodes=0, report=False)
    with pytest.raises(EvalError, match='no such checkpoint'):
        evaluate(tmp_path / 'missing.pt', bags, episodes=0, report=False)
    with pytest.raises(ValueError, match='chunk_size: checkpoint has 6, caller expects 1'):
        evaluate(checkpoints['act'], bags, episodes=0, baseline_chunk1=checkpoints['act'], report=False)


def test_several_checkpoints_are_evaluated_as_one_averaged_policy(bags, checkpoints, normalizer, tmp_path, capsys):
    act = checkpoints['act']
    single = evaluate(act, bags, episodes=0, report=False, out_dir=tmp_path / 'single')
    twice = evaluate([act, act], bags, episodes=0, report=False, out_dir=tmp_path / 'twice')
    # the mean of two identical members is that member: the same actions, hence the same offline numbers. Not to the
    # last bit: two forward passes of one model may differ in the last float32 bits (a clean-clone CI beside two
    # other processes measured 0.92647 against 0.92634), and the offline protocol integrates its own actions, so
    # such a difference grows; an average that summed its members instead would move the L1 by far more
    assert twice['offline']['act']['action_l1_normalised'] == pytest.approx(
        single['offline']['act']['action_l1_normalised'], rel=2e-3)
    assert twice['checkpoints'] == [str(act), str(act)] and twice['rows'][0]['label'] == 'ACT (average of 2)'
    assert not twice['held_out_seen_in_training']
    # a member trained on the held-out episode makes the offline protocol no test (said in the metrics)
    other = make_checkpoint(tmp_path / 'other.pt', tiny_config(), normalizer, zero_head=True,
                            train_episodes=['episode_001'], val_episode='episode_000')
    rc = cli.main(['eval', '--checkpoint', str(act), str(other), '--data', str(bags), '--episodes', '0',
                   '--out', str(tmp_path / 'mixed'), '--json', '--threads', '1', '--no-progress'])
    out = capsys.readouterr()
    mixed = json.loads(out.out)
    assert rc == 0 and mixed['held_out_episode'] == 'episode_001' and mixed['held_out_seen_in_training']
    assert 'used for TRAINING' in out.err and 'other.pt (by name' in out.err
    assert mixed['offline']['act']['action_l1_normalised'] != pytest.approx(
        single['offline']['act']['action_l1_normalised'], rel=1e-6)
    assert sorted(mixed['train_episodes']) == ['episode_000', 'episode_001']
    with pytest.raises(EvalError, match=r'dig\.pt: .*trained for task'):
        evaluate([act, checkpoints['dig']], bags, episodes=0, report=False)
    wide = make_checkpoint(tmp_path / 'wide.pt', tiny_config(chunk_size=4), normalizer)
    with pytest.raises(EvalError, match=r'wide\.pt: cannot be averaged with .*chunk_size 4 \(first: 6\)'):
        evaluate([act, wide], bags, episodes=0, report=False)


def test_a_training_episode_is_told_from_a_fresh_bag_of_the_same_name_by_its_content(bags, normalizer, tmp_path,
                                                                                   capsys):
    import shutil

    from exact.policy.checkpoint import load_checkpoint
    from exact.policy.eval.evaluate import seen_in_training

    digests = {n: bagio.bag_digest(bags / n) for n in ('episode_000', 'episode_001')}
    assert digests['episode_000'] != digests['episode_001']
    recorded = {'episode_000': digests['episode_000']}
    new = load_checkpoint(make_checkpoint(tmp_path / 'new.pt', tiny_config(), normalizer,
                                          train_episodes=['episode_000'], val_episode='episode_001',
                                          train_episode_digests=recorded))
    old = load_checkpoint(make_checkpoint(tmp_path / 'old.pt', tiny_config(), normalizer,
                                          train_episodes=['episode_000'], val_episode='episode_001'))
    fresh = tmp_path / 'fresh' / 'episode_000'  # a new recording that only shares the training episode's name
    shutil.copytree(bags / 'episode_001', fresh)
    copy = tmp_path / 'copy' / 'renamed'  # the training episode under another name
    shutil.copytree(bags / 'episode_000', copy)
    assert bagio.bag_digest(copy) == digests['episode_000'] and bagio.bag_digest(fresh) == digests['episode_001']
    capsys.readouterr()
    assert seen_in_training(bags / 'episode_000', [new]) and 'same content' in capsys.readouterr().err
    assert not seen_in_training(fresh, [new]) and 'not its content' in capsys.readouterr().err
    assert seen_in_training(copy, [new]) and 'used for TRAINING' in capsys.readouterr().err
    assert not seen_in_training(bags / 'episode_001', [new]) and capsys.readouterr().err == ''
    # a checkpoint from before the digests: by name, and said so
    assert seen_in_training(fresh, [old]) and 'by name' in capsys.readouterr().err
    assert not seen_in_training(copy, [old])
    # one member with digests that says 'not this content' does not clear a member that trained on the name
    assert seen_in_training(fresh, [new, old])
    with pytest.raises(bagio.BagError, match='no metadata.yaml'):
        bagio.bag_digest(tmp_path)
    for f in copy.glob('*.mcap'):
        f.unlink()
    with pytest.raises(bagio.BagError, match='no storage file'):
        bagio.bag_digest(copy)


def test_baselines_keep_plain_act_next_to_a_config_that_executes_otherwise(bags, normalizer, tmp_path):
    path = make_checkpoint(tmp_path / 'newest.pt', tiny_config(temporal_ensemble_m=-0.2), normalizer,
                           train_episodes=['episode_000'], val_episode='episode_001')
    m = evaluate(path, bags, episodes=0, report=False, baselines=True, out_dir=tmp_path / 'e')
    rows = {r['name']: r for r in m['rows']}
    assert list(rows)[:3] == ['act', 'act_config', 'act_no_ensembling']
    assert rows['act']['execution'] == 'ensemble:m=0.01' and rows['act_config']['execution'] == 'config'
    assert 'm=-0.2' in rows['act_config']['description'] or '-0.2' in rows['act_config']['description']
    # the two executions of the same weights really differ offline
    assert m['offline']['act']['action_l1_normalised'] != m['offline']['act_config']['action_l1_normalised']
