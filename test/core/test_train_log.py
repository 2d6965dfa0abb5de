"""Training logs: the per-step CSV and the TensorBoard event files (read back by TensorBoard's own reader), ``--set``
overrides, the kept checkpoints, a resumed run's log, and the units and titles of what a run reports."""

from __future__ import annotations

import csv
import json

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from test_train_dataset import tiny_config, write_bags

from exact import cli
from exact.config import ConfigError
from exact.constants import JOINT_NAMES
from exact.policy.checkpoint import load_checkpoint
from exact.policy.config import load_policy_config, save_policy_config
from exact.policy.training import train as tr
from exact.policy.training.cli import parse_set
from exact.policy.training.log import TRAIN_COLUMNS, val_columns

torch.set_num_threads(1)

STEPS = 20


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    write_bags(root)  # episode_000 (24 steps), _001 (30), _002 (36, held out)
    return root


@pytest.fixture(scope='module')
def run(bags, tmp_path_factory):
    """A 20-step L2 run through the command line: members 3 in the file, --members 1, lr and kl_weight --set."""
    cfg = tmp_path_factory.mktemp('cfg') / 'three.yaml'
    save_policy_config(cfg, tiny_config(members=3, action_loss='l2'))
    out = tmp_path_factory.mktemp('runs') / 'logged'
    rc = cli.main(['train', '--task', 'reach', '--data', str(bags), '--config', str(cfg), '--out', str(out),
                   '--steps', str(STEPS), '--val-every', '5', '--checkpoint-every', '5', '--keep-checkpoints', '2',
                   '--members', '1', '--set', 'lr=2e-3', '--set', 'kl_weight=0.5', '--threads', '1',
                   '--no-progress'])
    assert rc == 0
    return out


def _rows(path):
    with open(path, newline='') as f:
        return list(csv.DictReader(f))


def _scalars(run_dir, tag):
    acc = EventAccumulator(str(run_dir / 'tensorboard'))
    acc.Reload()
    return [(e.step, e.value) for e in acc.Scalars(tag)]


def test_the_csv_has_a_row_per_step_and_the_validations(run):
    rows = _rows(run / 'train_log.csv')
    assert list(rows[0]) == [*TRAIN_COLUMNS, 'val_l1', *(f'val_l1_{j}_counts' for j in JOINT_NAMES)]
    assert [int(r['step']) for r in rows] == list(range(1, STEPS + 1))
    for r in rows:  # an L2 run: loss = L2 + kl_weight KL, the L1 logged beside
        assert float(r['loss']) == pytest.approx(float(r['l2']) + 0.5 * float(r['kl']), rel=1e-4, abs=1e-6)
        assert float(r['l1']) > 0 and float(r['lr']) == 2e-3 == float(r['backbone_lr'])
        assert float(r['step_time_s']) > 0
    validated = [int(r['step']) for r in rows if r['val_l1']]
    assert validated == [5, 10, 15, 20]
    ckpt = load_checkpoint(run / 'checkpoint.pt')
    assert [float(r['val_l1']) for r in rows if r['val_l1']] == pytest.approx(ckpt.extra['val_history']['l1'])
    assert [float(r['loss']) for r in rows] == pytest.approx(ckpt.extra['history']['loss'])
    metrics = json.loads((run / 'metrics.json').read_text())
    last = rows[-1]
    assert [float(last[f'val_l1_{j}_counts']) for j in JOINT_NAMES] == pytest.approx(metrics['val_l1_per_joint'])
    assert metrics['val_l1_unit'] == 'counts'


def test_tensorboard_reads_back_the_same_scalars(run):
    rows = _rows(run / 'train_log.csv')
    loss = _scalars(run, 'train/loss')
    assert [s for s, _ in loss] == list(range(1, STEPS + 1))
    assert [v for _, v in loss] == pytest.approx([float(r['loss']) for r in rows], rel=1e-6)
    assert [v for _, v in _scalars(run, 'train/l2')] == pytest.approx([float(r['l2']) for r in rows], rel=1e-6)
    val = _scalars(run, 'val/l1')
    assert val == [(int(r['step']), pytest.approx(float(r['val_l1']), rel=1e-6)) for r in rows if r['val_l1']]
    assert [s for s, _ in _scalars(run, 'val/l1_boom')] == [5, 10, 15, 20]
    tags = EventAccumulator(str(run / 'tensorboard'))
    tags.Reload()
    assert {'train/loss', 'train/l1', 'train/l2', 'train/kl', 'train/lr', 'val/l1'} <= set(tags.Tags()['scalars'])


def test_the_run_config_records_the_overrides_and_the_trainings_run(run):
    used = load_policy_config(run / 'config.yaml')
    assert used.lr == 2e-3 and used.kl_weight == 0.5 and used.members == 1 and used.action_loss == 'l2'
    assert load_checkpoint(run / 'best.pt').config == used


def test_best_and_the_last_n_checkpoints_are_kept(run):
    kept = sorted(p.name for p in (run / 'checkpoints').iterdir())
    assert kept == ['step_0000015.pt', 'step_0000020.pt']
    assert load_checkpoint(run / 'checkpoints' / 'step_0000015.pt').step == 15
    metrics = json.loads((run / 'metrics.json').read_text())
    assert load_checkpoint(run / 'best.pt').step == metrics['best_step']


def test_a_resumed_run_continues_the_log_without_repeated_steps(bags, tmp_path):
    kwargs = dict(val_every=3, threads=1, progress=False)
    out = tmp_path / 'split'
    tr.train(tiny_config(), 'reach', bags, out, steps=6, **kwargs)
    # pretend the process died after logging steps 7 and 8 that no checkpoint holds
    with open(out / 'train_log.csv', 'a', newline='') as f:
        f.write('7,9,9,,9,0.001,0.001,0.1,,,,,\n8,9,9,,9,0.001,0.001,0.1,,,,,\n')
    tr.train(None, 'reach', bags, out, resume=out / 'checkpoint.pt', steps=9, **kwargs)
    rows = _rows(out / 'train_log.csv')
    assert [int(r['step']) for r in rows] == list(range(1, 10)) and float(rows[6]['loss']) != 9.0
    assert [s for s, _ in _scalars(out, 'train/loss')] == list(range(1, 10))
    assert [s for s, _ in _scalars(out, 'val/l1')] == [3, 6, 9]


def test_set_parses_yaml_values_and_a_bad_key_or_value_is_named():
    assert parse_set('lr=3e-4') == ('lr', 3e-4) and parse_set('image_streams=[camera, dig]') == (
        'image_streams', ['camera', 'dig'])
    for bad in ('lr', '=3'):
        with pytest.raises(Exception, match='KEY=VALUE'):
            parse_set(bad)
    cfg = tiny_config()
    assert tr.apply_overrides(cfg, {'lr': 3e-4, 'members': 2}) == cfg.replace(lr=3e-4, members=2)
    with pytest.raises(ConfigError, match=r"--set lrr=0.1: .*unknown key\(s\) \['lrr'\]"):
        tr.apply_overrides(cfg, {'lrr': 0.1})
    with pytest.raises(ConfigError, match='--set action_loss=.*huber'):
        tr.apply_overrides(cfg, {'action_loss': 'huber'})


def test_units_and_titles_name_what_was_computed(bags):
    assert val_columns('effective lever')[1] == 'val_l1_swing_lever' and val_columns('rad')[4] == 'val_l1_bucket_rad'
    with pytest.raises(ValueError, match='furlongs'):
        val_columns('furlongs')
    lever = tr.EpisodeDataset(bags / 'episode_002', tiny_config(valve_dead_zone=(0.1, 0.1, 0.1, 0.1)), task='reach',
                              progress=False)
    assert tr.action_unit(lever) == 'effective lever'
    counts = tr.EpisodeDataset(bags / 'episode_002', tiny_config(), task='reach', progress=False)
    assert tr.action_unit(counts) == 'counts'
    assert tr.loss_curve_titles(10.0, 'l2')[0] == 'loss = L2 + 10 KL'
    assert tr.loss_curve_titles(1.0, 'l1')[:2] == ('loss = L1 + 1 KL', 'L1 of the normalised actions')
