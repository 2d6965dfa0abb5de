"""The stages of ``exact train`` and ``exact eval``, each on its own (issue 17): configuration, processes, data,
model, one step, the loop and its metrics; the checkpoints, rows, held-out data, offline protocol, closed loop and
outputs of an evaluation; the one ``json_safe`` and the light command lines.

Tiny everything, as in test_train.py (synthetic bags) and test_eval.py (two simulator bags at 24x32).
"""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys

import numpy as np
import pytest
import torch
from test_eval import make_checkpoint
from test_eval import tiny_config as eval_config
from test_train_dataset import tiny_config, write_bags

from exact.data import bagio, schema
from exact.jsonutil import json_safe
from exact.policy.checkpoint import CheckpointError
from exact.policy.eval import evaluate as ev
from exact.policy.eval.protocols import ClosedLoopConfig
from exact.policy.normalize import Normalizer
from exact.policy.training import train as tr
from exact.policy.training.cli import summary_line

torch.set_num_threads(1)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    write_bags(root)  # episode_000 (24 steps), _001 (30), _002 (36, held out)
    return root


# ----------------------------------------------------------------------------------------------------------
# training


def test_plan_run_resolves_the_task_the_periods_and_refuses_what_does_not_fit(bags, tmp_path):
    plan, ckpt = tr.plan_run(tiny_config(), 'dig_dump', tmp_path / 'run', steps=40, seed=5)
    assert ckpt is None and plan.start_step == 0 and plan.total_steps == 40 == plan.cfg.training_steps
    assert plan.cfg.image_streams == ('camera', 'dig', 'dump') and plan.cfg.seed == 5
    assert plan.val_every == 2 and plan.checkpoint_every == 2  # steps // 20, and as val_every
    assert any('image_streams' in n for n in plan.notes)
    plan, _ = tr.plan_run(tiny_config(), 'reach', tmp_path / 'run', val_every=7, checkpoint_every=3)
    assert (plan.val_every, plan.checkpoint_every, plan.total_steps) == (7, 3, 10)
    with pytest.raises(ValueError, match='config is required'):
        tr.plan_run(None, 'reach', tmp_path / 'run')
    with pytest.raises(ValueError, match='unknown task'):
        tr.plan_run(tiny_config(), 'dance', tmp_path / 'run')


def test_setup_process_sets_threads_and_seeds_every_generator():
    cfg = tiny_config(seed=3)
    device = tr.setup_process(cfg, tr._Dist(), threads=1)
    a = (random.random(), np.random.rand(), torch.rand(1).item())
    tr.setup_process(cfg, tr._Dist(), threads=1)
    assert (random.random(), np.random.rand(), torch.rand(1).item()) == a
    assert device == torch.device('cpu') and torch.get_num_threads() == 1


def test_load_data_holds_out_the_last_bag_and_shares_the_normaliser(bags):
    cfg, _ = tr.resolve_task_config(tiny_config(), 'reach')
    data = tr.load_data(cfg, 'reach', bags, log=False)
    assert data.train_set.names == ['episode_000', 'episode_001'] and data.val_set.names == ['episode_002']
    assert len(data.train_set) == 24 + 30 and len(data.val_set) == 36
    assert data.val_set.normalizer is data.train_set.normalizer
    assert data.info['action_topics'] and data.load_time > 0
    named = tr.load_data(cfg, 'reach', bags, val_episode='episode_000', log=False)
    assert named.val_set.names == ['episode_000']


def test_build_model_is_seeded_and_train_step_lowers_the_loss(bags):
    cfg, _ = tr.resolve_task_config(tiny_config(), 'reach')
    data = tr.load_data(cfg, 'reach', bags, log=False)
    a, b = tr.build_model(cfg, None, torch.device('cpu')), tr.build_model(cfg, None, torch.device('cpu'))
    assert a.initial_digests == b.initial_digests == [tr.weight_digest(a.model)]
    assert a.net.model is a.model  # the loss as a module (what DDP wraps)
    batch = data.train_set.batch(range(8))
    losses = []
    for step in range(8):
        torch.manual_seed(step)
        loss, l1, kl = (tr.train_step(a, batch, cfg, torch.device("cpu"))[k] for k in ("loss", "l1", "kl"))
        assert all(math.isfinite(v) for v in (loss, l1, kl))
        losses.append(loss)
    assert losses[-1] < losses[0]
    assert tr.weight_digest(a.model) != b.initial_digests[0]


def test_train_loop_and_metrics_on_their_own(bags, tmp_path):
    plan, _ = tr.plan_run(tiny_config(), 'reach', tmp_path, steps=4, val_every=2)
    data = tr.load_data(plan.cfg, 'reach', bags, log=False)
    parts = tr.build_model(plan.cfg, None, torch.device('cpu'))
    history = tr.History.from_checkpoint(None)
    files = tr.RunFiles(tmp_path, {'task': 'reach'}, 'test')
    loop = tr.train_loop(plan, data, parts, history, files, tr._Dist(), torch.device('cpu'), 'reach')
    assert history.history['step'] == [1, 2, 3, 4] and history.val_history['step'] == [2, 4]
    assert files.checkpoint.is_file() and files.best.is_file() and (tmp_path / 'loss_curve.png').is_file()
    assert loop.batch_size == 8 and loop.step_time > 0 and loop.last_val['unit'] == 'counts'
    m = tr.train_metrics(plan, data, parts, history, loop, tr._Dist(), torch.device('cpu'), 'reach',
                         revision='test', wall_start=0.0)
    assert m['steps'] == 4 and m['val_l1'] == history.val_history['l1'][-1] and m['ranks_in_sync']
    assert m['best_val_l1'] == min(history.val_history['l1']) and m['weight_sha256'] == tr.weight_digest(parts.model)
    line = summary_line(m, tmp_path)
    assert line.startswith('reach: 4 steps, train L1 ') and line.endswith(f'wrote {tmp_path}')


def test_history_round_trips_through_a_checkpoint(bags, tmp_path):
    result = tr.train(tiny_config(), 'reach', bags, tmp_path / 'run', steps=2, val_every=1, threads=1,
                      progress=False)
    ckpt = tr.load_checkpoint(result.checkpoint)
    history = tr.History.from_checkpoint(ckpt)
    assert history.history['step'] == [1, 2] and history.best_step == result.metrics['best_step']
    assert history.extra() == {k: ckpt.extra[k] for k in ('history', 'val_history', 'best_val_l1', 'best_step')}
    with pytest.raises(CheckpointError, match="trained for task 'reach'"):
        tr.plan_run(None, 'dig_dump', tmp_path / 'run', resume=result.checkpoint, steps=4)


# ----------------------------------------------------------------------------------------------------------
# evaluation


@pytest.fixture(scope='module')
def sim_bags(tmp_path_factory):
    from exact.sim.generate import generate

    root = tmp_path_factory.mktemp('sim') / 'reach'
    generate('reach', 2, root, resolution=(24, 32), seed=0, lidar_beams=(32, 256), progress=False)
    return root


@pytest.fixture(scope='module')
def run_dir(sim_bags, tmp_path_factory):
    eps = bagio.load_episodes(sim_bags, topics=[schema.JOINT_STATES, schema.VALVE_CMD])
    normalizer = Normalizer.fit([e.joints for e in eps], [e.valve for e in eps])
    root = tmp_path_factory.mktemp('ckpt')
    split = {'train_episodes': ['episode_000'], 'val_episode': 'episode_001'}
    make_checkpoint(root / 'act' / 'checkpoint.pt', eval_config(), normalizer, **split)
    make_checkpoint(root / 'other.pt', eval_config(), normalizer, task='dig_dump')
    return root


def test_load_policy_and_build_rows(run_dir):
    policy = ev.load_policy(run_dir / 'act', device='cpu')
    assert policy.task == 'reach' and policy.path == run_dir / 'act' / 'checkpoint.pt' and not policy.members
    assert policy.source == run_dir / 'act' and policy.paths == [str(policy.path)]
    with pytest.raises(ev.EvalError, match="trained for task 'reach', not 'dig_dump'"):
        ev.load_policy(run_dir / 'act', task='dig_dump')
    assert [r.name for r in ev.build_rows(policy)] == ['act']
    rows = ev.build_rows(policy, baselines=True, executions=['horizon:h=3', 'off'])
    # the config executes as ACT (ensemble, m = 0.01): no 'act_config' row; default_change is horizon 2 of chunk 6
    assert [r.name for r in rows] == ['act', 'act_no_ensembling', 'act_horizon_h2', 'act_horizon_h3', 'act_off']
    assert rows[0].execution.spec == 'ensemble:m=0.01' and rows[1].execution.spec == 'off'
    with pytest.raises(ValueError, match='horizon 9 exceeds'):
        ev.build_rows(policy, executions=['horizon:h=9'])
    # --act-execution: the one 'act' row runs that execution (as act_policy -p execution:=SPEC)
    rows = ev.build_rows(policy, act_execution='ensemble:m=-0.2', executions=['off'])
    assert [r.name for r in rows] == ['act', 'act_off'] and rows[0].execution.spec == 'ensemble:m=-0.2'
    with pytest.raises(ev.EvalError, match='act_execution: not with baselines'):
        ev.build_rows(policy, baselines=True, act_execution='off')
    with pytest.raises(ValueError, match='horizon 9 exceeds'):
        ev.build_rows(policy, act_execution='horizon:h=9')


def test_load_held_out_and_the_offline_protocol(run_dir, sim_bags):
    policy = ev.load_policy(run_dir / 'act')
    held = ev.load_held_out(sim_bags, policy)
    assert held.episode.name == 'episode_001' and [b.name for b in held.train_bags] == ['episode_000']
    assert not held.seen and held.recorded_size == (24, 32) and held.dt == pytest.approx(0.1)
    assert held.valve_model_name.endswith('paper_linear.yaml') and len(held.arrays) >= 16
    assert set(held.first_images) == {'camera'} and np.all(np.isfinite(held.demo_valves[0]))
    rows = ev.build_rows(policy, executions=['off'])
    results, metrics = ev.run_offline(rows, held)
    assert set(results) == set(metrics) == {'act', 'act_off'}
    steps = metrics['act']['steps']
    assert metrics['act']['queries'] == steps and metrics['act_off']['queries'] == math.ceil(steps / 6)
    assert metrics['act'] == ev.offline_metrics(results['act'], policy.checkpoint.normalizer, held.machine) | {
        'policy_step': metrics['act']['policy_step']}  # the timings differ from call to call
    assert set(metrics['act']['action_l1']) == {'swing', 'boom', 'stick', 'bucket'}


def test_closed_loop_assemble_and_write(run_dir, sim_bags, tmp_path):
    policy = ev.load_policy(run_dir / 'act')
    held = ev.load_held_out(sim_bags, policy)
    rows = ev.build_rows(policy)
    none = ev.run_closed_loop(rows, held, policy, ClosedLoopConfig(episodes=0), sim_bags)
    assert set(none.info) == {'config', 'rows'} and none.info['rows'] == {} and none.episodes == {}
    cfg = ClosedLoopConfig(episodes=1, max_steps=5, render_resolution=held.recorded_size, lidar_beams=(32, 256))
    closed = ev.run_closed_loop(rows, held, policy, cfg, sim_bags, operator_reference=False)
    assert list(closed.info) == ['config', 'start_states', 'render_resolution', 'max_steps', 'rows']
    assert closed.info['rows']['act']['episodes'] == 1 and len(closed.episodes['act']) == 1
    assert closed.info['rows']['act'] == ev.closed_loop_metrics(closed.episodes['act'], closed.demo_valves) | {
        'policy_step': closed.info['rows']['act']['policy_step']}
    _, offline = ev.run_offline(rows, held)
    metrics = ev.assemble_metrics(policy, rows, held, offline, closed.info)
    assert metrics['format'] == ev.FORMAT and [r['name'] for r in metrics['table']] == ['act']
    assert metrics['hf_change'] == {'baseline': 'act', 'rows': {}}
    written = ev.write_outputs(tmp_path, metrics, {}, closed, held.machine, report=False, wall_start=0.0)
    assert json.loads((tmp_path / ev.METRICS_FILE).read_text()) == written
    assert written['files'] == {'metrics': str(tmp_path / ev.METRICS_FILE)} and written['wall_time_s'] > 0
    assert 'act' in ev.format_table(written)


# ----------------------------------------------------------------------------------------------------------
# shared pieces


def test_json_safe_gives_plain_json():
    value = {1: np.float32(0.5), 'nan': math.nan, 'inf': np.float64(math.inf), 'arr': np.arange(3),
             'tuple': (np.int64(2), np.bool_(True)), 'nested': [{'x': np.array([[1.5]])}], 'text': 'a', 'none': None}
    out = json_safe(value)
    assert out == {'1': 0.5, 'nan': None, 'inf': None, 'arr': [0, 1, 2], 'tuple': [2, True],
                   'nested': [{'x': [[1.5]]}], 'text': 'a', 'none': None}
    assert type(out['tuple'][0]) is int and type(out['tuple'][1]) is bool
    assert json.loads(json.dumps(out, allow_nan=False)) == out


def test_the_command_lines_do_not_import_torch():
    code = ('import sys\n'
            'from exact import cli\n'
            'for c in ("train", "eval"):\n'
            '    cli.build_parser(c)\n'
            'cli.build_parser(None).format_help()\n'
            'assert "torch" not in sys.modules, "torch imported"\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
