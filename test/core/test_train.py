"""``exact train``: a short run writes every file and the loss falls, resume repeats the straight run exactly,
DDP with 2 gloo processes keeps the ranks in sync, and the checkpoint drives a PolicyRunner."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import numpy as np
import pytest
import torch
from test_train_dataset import SRC_H, SRC_W, frame, tiny_config, write_bags

from exact import cli
from exact.constants import VALVE_MAX, VALVE_MIN
from exact.data import bagio
from exact.policy.checkpoint import CheckpointError, load_checkpoint
from exact.policy.config import load_policy_config, save_policy_config
from exact.policy.inference import PolicyRunner
from exact.policy.training.dataset import EpisodeDataset
from exact.policy.training.train import evaluate, step_seed, train, weight_digest

torch.set_num_threads(1)

STEPS = 40


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    write_bags(root)  # episode_000 (24 steps), _001 (30), _002 (36, held out)
    return root


@pytest.fixture(scope='module')
def config_file(tmp_path_factory):
    path = tmp_path_factory.mktemp('cfg') / 'tiny.yaml'
    save_policy_config(path, tiny_config(dropout=0.1))
    return path


@pytest.fixture(scope='module')
def reach_run(bags, config_file, tmp_path_factory):
    """One short run through the command line (in this process)."""
    out = tmp_path_factory.mktemp('runs') / 'reach'
    rc = cli.main(['train', '--task', 'reach', '--data', str(bags), '--config', str(config_file), '--out', str(out),
                   '--steps', str(STEPS), '--val-every', '10', '--threads', '1', '--no-progress'])
    assert rc == 0
    return out


def test_short_run_writes_every_file_and_the_loss_falls(reach_run, bags):
    for name in ('checkpoint.pt', 'best.pt', 'loss_curve.png', 'metrics.json', 'config.yaml'):
        assert (reach_run / name).stat().st_size > 0, name
    metrics = json.loads((reach_run / 'metrics.json').read_text())
    assert metrics['steps'] == STEPS and metrics['task'] == 'reach' and metrics['world_size'] == 1
    assert metrics['train_episodes'] == ['episode_000', 'episode_001'] and metrics['val_episode'] == 'episode_002'
    assert metrics['train_samples'] == 24 + 30 and metrics['val_samples'] == 36
    assert metrics['final']['loss'] < 0.5 * metrics['first']['loss']
    assert metrics['final']['l1'] < metrics['first']['l1']
    assert metrics['samples_per_s'] > 0 and metrics['wall_time_s'] >= metrics['train_time_s'] > 0
    assert len(metrics['val_l1_per_joint']) == 4 and metrics['val_l1_unit'] == 'counts'
    used = load_policy_config(reach_run / 'config.yaml')
    assert used.image_streams == ('camera',) and used.training_steps == STEPS
    ckpt = load_checkpoint(reach_run / 'checkpoint.pt')
    assert ckpt.step == STEPS and ckpt.optimizer_state is not None and ckpt.extra['task'] == 'reach'
    # each episode's content digest, by which exact eval tells a training episode from a fresh bag of its name
    assert ckpt.extra['train_episode_digests'] == {n: bagio.bag_digest(bags / n) for n in metrics['train_episodes']}
    assert ckpt.extra['val_episode_digest'] == bagio.bag_digest(bags / 'episode_002')
    assert ckpt.extra['val_history']['step'] == [10, 20, 30, 40] and len(ckpt.extra['history']['loss']) == STEPS
    best = load_checkpoint(reach_run / 'best.pt')
    assert best.step == metrics['best_step'] and best.extra['task'] == 'reach'
    assert min(ckpt.extra['val_history']['l1']) == pytest.approx(metrics['best_val_l1'])
    assert weight_digest(ckpt.model) == metrics['weight_sha256']


def test_checkpoint_drives_a_policy_runner(reach_run, bags):
    runner = PolicyRunner.from_checkpoint(reach_run / 'best.pt', expected={'image_streams': ['camera']}, resize=True)
    runner.reset()
    joints = np.array([0.1, -0.3, 1.2, 0.0])
    for _ in range(3):
        action, chunk = runner.step(joints, {'camera': frame(joints, 0)})  # a recorded-size frame, resized
    assert action.shape == (4,) and chunk.shape == (6, 4)
    assert np.all(np.isfinite(chunk)) and np.all((chunk > VALVE_MIN) & (chunk < VALVE_MAX))  # [counts]
    with pytest.raises(CheckpointError, match='image_streams'):
        PolicyRunner.from_checkpoint(reach_run / 'best.pt', expected={'image_streams': ['camera', 'dig', 'dump']})


def test_joint_task_trains_on_three_streams(bags, tmp_path):
    result = train(tiny_config(), 'dig_dump_return', bags, tmp_path / 'ret', steps=3, threads=1, progress=False)
    assert result.metrics['image_streams'] == ['camera', 'dig', 'dump'] and result.metrics['val_l1_unit'] == 'rad'
    runner = PolicyRunner.from_checkpoint(result.checkpoint, expected={'action_mode': 'joint'})
    joints = np.array([0.1, -0.3, 1.2, 0.0])
    images = {s: np.zeros((32, 48, 3), np.uint8) for s in ('camera', 'dig', 'dump')}
    action, chunk = runner.step(joints, images)
    assert action.shape == (4,) and chunk.shape == (6, 4) and np.all(np.abs(chunk) < np.pi)  # [rad]
    assert SRC_H > 32 and SRC_W > 48  # the dataset really resized the recorded frames


def test_resume_repeats_the_straight_run_exactly(bags, config_file, tmp_path):
    kwargs = dict(val_every=3, threads=1, progress=False)
    straight = train(config_file, 'reach', bags, tmp_path / 'straight', steps=6, **kwargs)
    train(config_file, 'reach', bags, tmp_path / 'split', steps=3, **kwargs)
    resumed = train(None, 'reach', bags, tmp_path / 'split', resume=tmp_path / 'split' / 'checkpoint.pt', steps=6,
                    **kwargs)
    assert resumed.metrics['start_step'] == 3 and resumed.metrics['steps'] == 6
    a, b = load_checkpoint(straight.checkpoint), load_checkpoint(resumed.checkpoint)
    # bitwise: same thread count, CPU kernels are deterministic, and the noise of a step depends on (seed, step)
    for name, tensor in a.model.state_dict().items():
        assert torch.equal(tensor, b.model.state_dict()[name]), name
    assert a.extra['history'] == b.extra['history'] and a.extra['val_history'] == b.extra['val_history']
    assert straight.metrics['weight_sha256'] == resumed.metrics['weight_sha256']
    # a resumed run must not change what defines the model, the task or the data
    with pytest.raises(CheckpointError, match=r'lr: checkpoint 0.001, given 0.01'):
        train(tiny_config(lr=1e-2, dropout=0.1), 'reach', bags, tmp_path / 'split', resume=resumed.checkpoint,
              steps=9, **kwargs)
    with pytest.raises(CheckpointError, match="trained for task 'reach', not 'dig_dump'"):
        train(None, 'dig_dump', bags, tmp_path / 'split', resume=resumed.checkpoint, steps=9, **kwargs)
    with pytest.raises(ValueError, match='holds a run already'):
        train(config_file, 'reach', bags, tmp_path / 'split', steps=6, **kwargs)
    assert step_seed(0, 3) != step_seed(0, 4) != step_seed(0, 4, rank=1)


def test_augmentation_changes_training_and_stays_reproducible(bags, tmp_path):
    kwargs = dict(val_every=3, threads=1, progress=False)
    plain = train(tiny_config(), 'reach', bags, tmp_path / 'plain', steps=3, **kwargs)
    for name, changes in (('shift', dict(augment_shift=3)), ('noise', dict(augment_state_noise=0.2))):
        a = train(tiny_config(**changes), 'reach', bags, tmp_path / f'{name}_a', steps=3, **kwargs)
        b = train(tiny_config(**changes), 'reach', bags, tmp_path / f'{name}_b', steps=3, **kwargs)
        assert a.metrics['weight_sha256'] == b.metrics['weight_sha256'], name  # seeded per step
        assert a.metrics['weight_sha256'] != plain.metrics['weight_sha256'], name  # the inputs were changed
        assert load_policy_config(tmp_path / f'{name}_a' / 'config.yaml') == tiny_config(**changes, training_steps=3)
        # validation sees the inputs as recorded: the final weights on the plain held-out episode give its L1
        ckpt = load_checkpoint(a.checkpoint)
        val_set = EpisodeDataset(bags / 'episode_002', ckpt.config, task='reach', normalizer=ckpt.normalizer,
                                 progress=False)
        assert evaluate(ckpt.model, val_set, 'cpu', 64)['l1'] == pytest.approx(a.metrics['val_l1'], rel=1e-6)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_ddp_two_gloo_processes_stay_in_sync(bags, config_file, tmp_path):
    out = tmp_path / 'ddp'
    env = {**os.environ, 'MASTER_ADDR': '127.0.0.1', 'OMP_NUM_THREADS': '1'}
    cmd = [sys.executable, '-m', 'torch.distributed.run', '--nproc_per_node=2', '--master_addr=127.0.0.1',
           f'--master_port={_free_port()}', '-m', 'exact.policy.training', '--task', 'reach', '--data', str(bags),
           '--config', str(config_file), '--out', str(out), '--steps', '16', '--val-every', '8', '--no-progress']
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['world_size'] == 2 and metrics['global_batch_size'] == 2 * metrics['batch_size']
    assert metrics['threads'] == max(1, len(os.sched_getaffinity(0)) // 2)  # two processes share the cores
    digests, initial = metrics['rank_weight_sha256'], metrics['initial_weight_sha256']
    assert len(digests) == 2 and digests[0] == digests[1] and initial[0] == initial[1] and metrics['ranks_in_sync']
    assert digests[0] != initial[0]  # it did train
    assert metrics['final']['loss'] < metrics['first']['loss']
    ckpt = load_checkpoint(out / 'checkpoint.pt')
    assert weight_digest(ckpt.model) == digests[0] and ckpt.extra['world_size'] == 2


def test_members_train_one_policy_per_seed_and_run_as_their_average(bags, config_file, tmp_path, capsys):
    from exact.policy.checkpoint import run_checkpoints
    from exact.policy.inference import PolicyAverage

    out = tmp_path / 'avg'
    rc = cli.main(['train', '--task', 'reach', '--data', str(bags), '--config', str(config_file), '--out', str(out),
                   '--steps', '4', '--members', '2', '--seed', '5', '--threads', '1', '--no-progress'])
    text = capsys.readouterr().out
    assert rc == 0 and 'member 1/2 (seed 5)' in text and 'member 2/2 (seed 6)' in text
    files = run_checkpoints(out)
    assert files == [out / 'member_0' / 'checkpoint.pt', out / 'member_1' / 'checkpoint.pt']
    seeds = [load_checkpoint(f).config.seed for f in files]
    assert seeds == [5, 6] and weight_digest(load_checkpoint(files[0]).model) != weight_digest(
        load_checkpoint(files[1]).model)
    avg = PolicyAverage.from_checkpoints(files)
    assert len(avg.members) == 2
    # a run directory, a file and a members run; the sort is by member number (member_10 after member_2)
    assert run_checkpoints(files[0]) == [files[0]] and run_checkpoints(out / 'member_0') == [files[0]]
    for i in (2, 10):
        (tmp_path / 'many' / f'member_{i}').mkdir(parents=True)
        (tmp_path / 'many' / f'member_{i}' / 'checkpoint.pt').write_bytes(b'x')
    assert [p.parent.name for p in run_checkpoints(tmp_path / 'many')] == ['member_2', 'member_10']
    with pytest.raises(CheckpointError, match='no checkpoint.pt, best.pt or member_'):
        run_checkpoints(tmp_path / 'many' / 'member_2' / '..' / '..')
    with pytest.raises(CheckpointError, match='no such checkpoint'):
        run_checkpoints(tmp_path / 'nothing')
    assert cli.main(['train', '--task', 'reach', '--data', str(bags), '--out', str(out), '--members', '2',
                     '--resume', str(files[0])]) == 2
    # the config's members is the default (cpu.yaml: 3); --members 1 overrides it
    two = tmp_path / 'two.yaml'
    save_policy_config(two, tiny_config(members=2))
    assert cli.main(['train', '--task', 'reach', '--data', str(bags), '--config', str(two), '--out',
                     str(tmp_path / 'cfg2'), '--steps', '2', '--threads', '1', '--no-progress']) == 0
    assert [p.parent.name for p in run_checkpoints(tmp_path / 'cfg2')] == ['member_0', 'member_1']
    assert cli.main(['train', '--task', 'reach', '--data', str(bags), '--config', str(two), '--out',
                     str(tmp_path / 'one'), '--steps', '2', '--members', '1', '--threads', '1', '--no-progress']) == 0
    assert run_checkpoints(tmp_path / 'one') == [tmp_path / 'one' / 'checkpoint.pt']
    # what was run, not the file's: members 1 after --members 1 (the file says 2), 2 in each member of --members 2
    assert load_policy_config(tmp_path / 'one' / 'config.yaml').members == 1
    assert load_checkpoint(tmp_path / 'one' / 'checkpoint.pt').config.members == 1
    assert load_checkpoint(files[0]).config.members == 2
