"""Training data from bags: sample shapes, padding, normalisation, task settings, the split, clear errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from exact.data import bagio, schema
from exact.policy.config import PolicyConfig
from exact.policy.normalize import prepare_image
from exact.policy.training import dataset as D

torch.set_num_threads(1)

T0 = 1_700_000_000.0
H, W, K = 32, 48, 6
SRC_H, SRC_W = 48, 64  # recorded frame size; the dataset resizes to H x W


def tiny_config(**changes) -> PolicyConfig:
    """A model small enough to train in seconds on one thread."""
    base = dict(image_height=H, image_width=W, chunk_size=K, hidden_dim=32, num_heads=4, ff_dim=64,
                encoder_layers=1, decoder_layers=1, cvae_encoder_layers=1, backbone_base_width=8, norm_groups=4,
                backbone_blocks=(1, 1, 1, 1), dropout=0.0, lr=1e-3, batch_size=8, training_steps=10,
                grad_clip_norm=10.0, kl_weight=1.0)
    base.update(changes)
    return PolicyConfig(**base)


def episode_signals(n: int, seed: int):
    """Smooth joints [rad], valve commands [counts] and joint targets [rad] of one synthetic episode."""
    rng = np.random.default_rng(seed)
    s = np.arange(n) / n
    phase = rng.uniform(0, 2 * np.pi, size=4)
    joints = np.stack([0.6 * np.sin(2 * np.pi * s + phase[0]), -0.4 + 0.3 * s, 1.2 + 0.2 * np.cos(3 * s + phase[2]),
                       0.3 * np.sin(4 * s + phase[3])], axis=1)
    valves = np.clip(8190 + 3000 * np.stack([np.cos(2 * np.pi * s + phase[0]), np.ones(n) * 0.5,
                                             -np.sin(3 * s + phase[2]), np.cos(4 * s + phase[3])], axis=1), 0, 16380)
    targets = np.concatenate([joints[1:], joints[-1:]])  # the next measured pose
    return joints, np.rint(valves), targets


def frame(joints: np.ndarray, stream: int) -> np.ndarray:
    """An image whose content follows the joints (so the policy can use it)."""
    yy, xx = np.mgrid[0:SRC_H, 0:SRC_W] / np.array([SRC_H, SRC_W])[:, None, None]
    img = np.stack([128 + 100 * np.sin(6 * xx + 3 * joints[0] + stream),
                    128 + 100 * np.cos(5 * yy + 3 * joints[2]),
                    128 + 80 * np.sin(4 * (xx + yy) + 3 * joints[3])], axis=-1)
    return np.clip(img, 0, 255).astype(np.uint8)


def write_bag(path, n: int = 30, seed: int = 0, streams=('camera', 'dig', 'dump'), valve: bool = True,
              joint_target: bool = True, skip_valve=(), skip_frames=()) -> dict[str, np.ndarray]:
    """One schema bag of ``n`` steps at 10 Hz; ``skip_*`` leave out the messages of those steps."""
    joints, valves, targets = episode_signals(n, seed)
    with bagio.BagWriter(path) as bag:
        for k in range(n):
            t = T0 + 0.1 * k
            bag.write(schema.JOINT_STATES, bagio.make_joint_state(t, joints[k]))
            if valve and k not in skip_valve:
                bag.write(schema.VALVE_CMD, bagio.make_valve_command(t + 0.002, valves[k]))
            if joint_target:
                bag.write(schema.JOINT_TARGET, bagio.make_joint_state(t, targets[k]))
            for i, stream in enumerate(streams):
                if k in skip_frames:
                    continue
                img = frame(joints[k], i)
                if stream == 'camera':
                    bag.write(schema.CAMERA_FRONT, bagio.make_compressed_image(t, img, fmt='png'))
                else:
                    bag.write(schema.IMAGE_TOPICS[stream], bagio.make_image(t, img))
    return {'joints': joints, 'valve': valves, 'joint_target': targets}


def write_bags(root, lengths=(24, 30, 36), **kwargs) -> list[dict[str, np.ndarray]]:
    return [write_bag(root / f'episode_{i:03d}', n=n, seed=i, **kwargs) for i, n in enumerate(lengths)]


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    return root, write_bags(root)


def test_samples_shapes_padding_and_normalisation(bags):
    root, signals = bags
    cfg = tiny_config()
    data = D.EpisodeDataset(root, cfg, task='reach', progress=False)
    assert data.config.image_streams == ('camera',) and data.config.action_mode == 'valve'
    assert len(data) == 24 + 30 + 36 and data.names == ['episode_000', 'episode_001', 'episode_002']
    sample = data[0]
    assert sample['state'].shape == (4,) and sample['state'].dtype == torch.float32
    assert sample['images'].shape == (1, H, W, 3) and sample['images'].dtype == torch.uint8
    assert sample['actions'].shape == (K, 4) and sample['action_is_pad'].shape == (K,)
    # the normaliser is fitted on these episodes: the normalised data has mean 0 and std 1
    all_actions = np.concatenate([s['valve'] for s in signals])
    np.testing.assert_allclose(data.normalizer.action_mean, all_actions.mean(0))
    np.testing.assert_allclose(data.normalizer.action_std, np.maximum(all_actions.std(0), 1e-2))
    states = torch.stack([data[i]['state'] for i in range(len(data))]).double()
    np.testing.assert_allclose(states.mean(0), 0, atol=1e-5)
    np.testing.assert_allclose(states.std(0, unbiased=False), 1, atol=1e-4)
    # sample t of episode 1 holds joints[t] and actions t .. t + K - 1, padded past the end
    base = 24
    t = 27
    item = data[base + t]
    np.testing.assert_allclose(data.normalizer.unnormalize_action(item['actions'].double().numpy())[:3],
                               signals[1]['valve'][t:t + 3], atol=1e-2)
    np.testing.assert_array_equal(item['action_is_pad'], [False, False, False, True, True, True])
    assert not data[base + 30 - K]['action_is_pad'].any() and data[base + 30 - K + 1]['action_is_pad'][-1]
    np.testing.assert_allclose(data.normalizer.state_std * item['state'].double().numpy() + data.normalizer.state_mean,
                               signals[1]['joints'][t], atol=1e-5)
    # frames: decoded and resized once, to the config's resolution (PNG is lossless)
    expected = prepare_image(frame(signals[1]['joints'][t], 0), H, W)
    np.testing.assert_array_equal(item['images'][0].numpy(), expected)
    batch = data.batch([0, base + t])
    assert batch['images'].shape == (2, 1, H, W, 3) and torch.equal(batch['actions'][1], item['actions'])
    assert data.episodes[1].images.shape == (30, 1, H, W, 3) and data.image_bytes == len(data) * H * W * 3


def test_dig_tasks_use_three_streams_and_joint_actions(bags):
    root, signals = bags
    ep_dir = root / 'episode_000'
    dig = D.EpisodeDataset(ep_dir, tiny_config(), task='dig_dump', progress=False)
    assert dig.config.image_streams == ('camera', 'dig', 'dump') and dig.config.action_mode == 'valve'
    assert dig[3]['images'].shape == (3, H, W, 3)
    np.testing.assert_array_equal(dig[3]['images'][2].numpy(), prepare_image(frame(signals[0]['joints'][3], 2), H, W))
    ret = D.EpisodeDataset(ep_dir, tiny_config(), task='dig_dump_return', progress=False)
    assert ret.config.action_mode == 'joint'
    np.testing.assert_allclose(ret.episodes[0].actions, signals[0]['joint_target'], atol=1e-12)
    # a validation set normalises with the training set's statistics
    val = D.EpisodeDataset(root / 'episode_001', ret.config, normalizer=ret.normalizer, progress=False)
    assert val.normalizer is ret.normalizer


def test_task_resolution_precedence():
    cfg = tiny_config()
    out, notes = D.resolve_task_config(cfg, 'dig_dump')
    assert out.image_streams == ('camera', 'dig', 'dump') and out.action_mode == 'valve'
    assert D.resolve_task_config(out, 'dig_dump')[0] == out  # idempotent
    assert D.resolve_task_config(cfg, 'dig_dump_return')[0].action_mode == 'joint'
    # a config that deliberately says otherwise keeps its value (and the note says what the task would use)
    two, notes = D.resolve_task_config(cfg.replace(image_streams=('camera', 'dig')), 'dig_dump')
    assert two.image_streams == ('camera', 'dig') and 'from the config' in notes[0] and 'would use' in notes[0]
    # explicit arguments win over both
    assert D.resolve_task_config(cfg, 'dig_dump', streams=['camera'])[0].image_streams == ('camera',)
    assert D.resolve_task_config(cfg, 'reach', action_mode='joint')[0].action_mode == 'joint'
    with pytest.raises(ValueError, match='unknown task'):
        D.resolve_task_config(cfg, 'dance')


def test_task_tables_agree_with_the_operators():
    from exact import cli, constants
    from exact.operators.tasks import TASK_MODE, TASKS

    # one definition (exact.constants), the same objects everywhere, the command lines' choices included
    assert D.TASKS is TASKS is constants.TASKS == ('reach', 'dig_dump', 'dig_dump_return')
    assert D.TASK_ACTION_MODE is TASK_MODE is constants.TASK_ACTION_MODE
    for command in ('train', 'eval'):
        sub = cli.build_parser(command)._subparsers._group_actions[0].choices[command]
        task = next(a for a in sub._actions if a.dest == 'task')
        assert tuple(task.choices) == constants.TASKS, command


def test_split_holds_out_the_last_or_the_named_episode(bags):
    root, _ = bags
    train, held = D.split_episodes(root)
    assert [p.name for p in train] == ['episode_000', 'episode_001'] and held.name == 'episode_002'
    train, held = D.split_episodes([root / 'episode_002', root / 'episode_000', root / 'episode_001'],
                                   val_episode='episode_000')
    assert [p.name for p in train] == ['episode_001', 'episode_002'] and held.name == 'episode_000'
    with pytest.raises(ValueError, match="no bag named 'episode_9'.*episode_000"):
        D.split_episodes(root, 'episode_9')
    with pytest.raises(ValueError, match='at least 2 bags'):
        D.split_episodes(root / 'episode_000')


def test_missing_topic_or_stream_names_bag_and_topic(tmp_path):
    write_bag(tmp_path / 'no_valve', n=12, valve=False)
    with pytest.raises(D.DatasetError, match=r'no_valve \[/excavator/valve_cmd\]: topic missing: needed for the '
                                             r'actions \(action_mode valve\) \(task reach\)'):
        D.EpisodeDataset(tmp_path / 'no_valve', tiny_config(), task='reach', progress=False)
    write_bag(tmp_path / 'camera_only', n=12, streams=('camera',))
    with pytest.raises(D.DatasetError, match=r"camera_only \[/elevation/dig\]: topic missing: needed for image "
                                             r"stream 'dig'"):
        D.EpisodeDataset(tmp_path / 'camera_only', tiny_config(), task='dig_dump', progress=False)
    write_bag(tmp_path / 'valve_only', n=12, joint_target=False)
    with pytest.raises(D.DatasetError, match=r'\[/excavator/joint_target\]: topic missing'):
        D.EpisodeDataset(tmp_path / 'valve_only', tiny_config(), task='dig_dump_return', progress=False)


def test_unmatched_actions_and_frames_are_errors_not_dropped(tmp_path):
    write_bag(tmp_path / 'gaps', n=20, skip_valve=(4, 5, 11))
    with pytest.raises(D.DatasetError, match=r'gaps \[/excavator/valve_cmd\]: 3 of 20 steps have no action within '
                                             r'0.05 s of the joint state \(steps 4, 5, 11\)'):
        D.load_episode_arrays(tmp_path / 'gaps', tiny_config())
    write_bag(tmp_path / 'dropped_frames', n=20, streams=('camera',), skip_frames=(7, 8))
    with pytest.raises(D.DatasetError, match=r"\[/camera/front/image_raw/compressed\]: 2 of 20 steps have no "
                                             r"'camera' frame .*\(steps 7, 8\)"):
        D.load_episode_arrays(tmp_path / 'dropped_frames', tiny_config())


def test_too_few_steps(tmp_path):
    write_bag(tmp_path / 'short', n=4, streams=('camera',))
    with pytest.raises(D.DatasetError, match=r'short \[/excavator/joint_states\]: episode has 4 steps, fewer than '
                                             r'the 6 needed'):
        D.load_episode_arrays(tmp_path / 'short', tiny_config())
    assert len(D.load_episode_arrays(tmp_path / 'short', tiny_config(), min_steps=2)) == 4


def test_pause_steps_finds_released_levers_on_a_still_machine():
    n = 40
    q = np.zeros((n, 4))
    q[8:20, 0] = np.linspace(0, 1.1, 12)  # moving between the pauses
    q[20:, 0] = 1.1
    q[28:34, 1] = np.linspace(0, -0.5, 6)
    q[34:, 1] = -0.5
    q += np.random.default_rng(0).normal(0, 0.001, q.shape)  # encoder noise does not count as motion
    a = np.full((n, 4), 8190.0)
    a[7:19, 0] = 8190 + 3000 + np.arange(12)  # a held lever trembles: never a pause
    a[27:33, 1] = 8190 - 2500 - np.arange(6)
    a[22, 2] = 8191  # a blip breaks the pause in two, both long enough
    pause = D.pause_steps(q, a)
    # leading pause (0..6), the pause after the swing (21..26) cut by the blip at 22 into runs 21 (too short)
    # and 24..26 (23 changes the action back), never the moving steps, never the trailing stand-still
    assert pause[:6].all() and not pause[8:20].any() and not pause[27:34].any()
    assert pause[24:27].all() and not pause[21:24].any()
    assert not pause[36:].any()
    # a run shorter than PAUSE_MIN_STEPS is kept
    short = a.copy()
    short[24] = 8100
    short[26] = 8100.5
    assert not D.pause_steps(q, short)[25]
    # joint targets held while the machine still moves towards them: no pause
    targets = np.repeat(q[-1:], n, axis=0)
    assert not D.pause_steps(q, targets)[8:20].any()


def test_drop_pauses_trains_without_them_and_says_how_many(tmp_path):
    joints, valves, _ = episode_signals(30, 0)
    joints[:8] = joints[8]  # the operator waits before starting
    valves[:8] = 8190
    with bagio.BagWriter(tmp_path / 'episode_000') as bag:
        for k in range(30):
            t = T0 + 0.1 * k
            bag.write(schema.JOINT_STATES, bagio.make_joint_state(t, joints[k]))
            bag.write(schema.VALVE_CMD, bagio.make_valve_command(t + 0.002, valves[k]))
            bag.write(schema.CAMERA_FRONT, bagio.make_compressed_image(t, frame(joints[k], 0), fmt='png'))
    plain = D.EpisodeDataset(tmp_path, tiny_config(), task='reach', progress=False)
    dropped = D.EpisodeDataset(tmp_path, tiny_config(drop_pauses=True), task='reach', progress=False)
    assert plain.dropped_pause_steps == 0 and len(plain) == 30
    assert dropped.dropped_pause_steps == 8 and len(dropped) == 22  # step 8 is where the levers move: kept
    np.testing.assert_array_equal(dropped.episodes[0].actions, valves[8:])
    np.testing.assert_array_equal(dropped.episodes[0].images, plain.episodes[0].images[8:])


def test_final_hold_is_found_despite_lever_tremor_and_trimmed(tmp_path):
    n = 30
    joints, valves, _ = episode_signals(n, 1)
    joints[18:] = joints[18]  # the operator reached the goal at step 18 and holds
    valves[18:] = 8190 + np.random.default_rng(2).integers(-40, 40, (n - 18, 4))  # tremor inside the dead zone
    assert D.final_hold_start(joints, valves) == 19  # step 18 still moves: central difference with step 17
    assert not D.pause_steps(joints, valves).any()  # the trembling hand is no pause
    moving = np.cumsum(np.full((n, 4), 0.02), axis=0)
    assert D.final_hold_start(moving, valves) == n  # an episode that ends moving has no hold
    with bagio.BagWriter(tmp_path / 'episode_000') as bag:
        for k in range(n):
            t = T0 + 0.1 * k
            bag.write(schema.JOINT_STATES, bagio.make_joint_state(t, joints[k]))
            bag.write(schema.VALVE_CMD, bagio.make_valve_command(t + 0.002, valves[k]))
            bag.write(schema.CAMERA_FRONT, bagio.make_compressed_image(t, frame(joints[k], 0), fmt='png'))
    trimmed = D.EpisodeDataset(tmp_path, tiny_config(final_hold_keep=4), task='reach', progress=False)
    assert trimmed.trimmed_hold_steps == n - 23 and len(trimmed) == 23
    np.testing.assert_array_equal(trimmed.episodes[0].actions, valves[:23])
    assert D.EpisodeDataset(tmp_path, tiny_config(), task='reach', progress=False).trimmed_hold_steps == 0
    with pytest.raises(ValueError, match='final_hold_keep'):
        tiny_config(final_hold_keep=0)


def test_joint_task_drops_the_valve_dead_zone_and_says_so():
    cfg = tiny_config(valve_dead_zone=(0.22, 0.15, 0.18, 0.2))
    ret, notes = D.resolve_task_config(cfg, 'dig_dump_return')
    assert ret.action_mode == 'joint' and ret.valve_dead_zone is None
    assert any('valve_dead_zone: dropped' in n for n in notes)
    kept, _ = D.resolve_task_config(cfg, 'dig_dump')
    assert kept.valve_dead_zone == (0.22, 0.15, 0.18, 0.2)
