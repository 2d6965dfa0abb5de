"""Normalisation, checkpoint I/O and the PolicyRunner."""

import numpy as np
import pytest
import torch

from exact.policy.checkpoint import CheckpointError, load_checkpoint, save_checkpoint, source_revision
from exact.policy.config import PolicyConfig
from exact.policy.execution import TemporalEnsembler
from exact.policy.inference import PolicyRunner
from exact.policy.model.act import build_act, build_optimizer
from exact.policy.normalize import MIN_STD, Normalizer, images_to_tensor, prepare_image, stack_streams

torch.set_num_threads(1)

H, W, K = 32, 48, 5


def small_config(**changes) -> PolicyConfig:
    base = dict(image_streams=('camera', 'dig'), image_height=H, image_width=W, chunk_size=K, hidden_dim=32,
                num_heads=4, ff_dim=64, encoder_layers=1, decoder_layers=1, cvae_encoder_layers=1,
                backbone_base_width=8, norm_groups=4, inference_autocast='none')  # exact numbers: fp32
    base.update(changes)
    return PolicyConfig(**base)


def fitted_normalizer(seed: int = 0) -> Normalizer:
    rng = np.random.default_rng(seed)
    states = rng.normal([0.1, -0.5, 1.2, 0.3], [0.2, 0.1, 0.3, 0.001], size=(200, 4))
    actions = rng.normal(8190, 2000, size=(200, 4))
    return Normalizer.fit(states, actions)


def observations(cfg: PolicyConfig, steps: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        joints = rng.normal(size=4) * 0.2
        images = {s: rng.integers(0, 256, size=(cfg.image_height, cfg.image_width, 3), dtype=np.uint8)
                  for s in cfg.image_streams}
        yield joints, images


# --- normalisation ------------------------------------------------------------------------------------------

def test_normalizer_fit_clip_and_inverse():
    norm = fitted_normalizer()
    assert norm.state_std[3] == MIN_STD  # a (nearly) still joint is clipped
    assert np.all(norm.action_std > 1000)
    x = np.array([[8000.0, 8190.0, 9000.0, 0.0]])
    np.testing.assert_allclose(norm.unnormalize_action(norm.normalize_action(x)), x)
    t = torch.tensor(x, dtype=torch.float64)
    torch.testing.assert_close(norm.normalize_action(t), torch.tensor(norm.normalize_action(x)))
    assert norm.normalize_state(torch.zeros(2, 4)).dtype == torch.float32
    again = Normalizer.from_dict(norm.to_dict())
    for key, value in norm.to_dict().items():
        assert getattr(again, key).tolist() == value


def test_normalizer_fit_over_episode_lists_and_bad_data():
    a, b = np.ones((3, 4)), np.zeros((5, 4))
    norm = Normalizer.fit([a, b], [a, b])
    np.testing.assert_allclose(norm.state_mean, 3 / 8)
    with pytest.raises(ValueError, match='non-finite'):
        Normalizer.fit(np.full((2, 4), np.nan), np.ones((2, 4)))
    with pytest.raises(ValueError, match='actions'):
        Normalizer.fit(np.ones((2, 4)), [])
    with pytest.raises(ValueError, match='ckpt:normalizer'):
        Normalizer.from_dict({'state_mean': [0.0]}, where='ckpt:normalizer')


def test_image_conversion_and_stream_stacking():
    img = np.zeros((2, 4, 3), dtype=np.uint8)
    img[0, 0] = 255
    x = images_to_tensor(img)
    assert x.shape == (3, 2, 4) and x.dtype == torch.float32
    assert x[:, 0, 0].tolist() == [1.0, 1.0, 1.0] and x[:, 1, 1].tolist() == [-1.0, -1.0, -1.0]
    with pytest.raises(ValueError, match='uint8'):
        images_to_tensor(img.astype(np.float32))
    frames = {'camera': np.zeros((H, W, 3), np.uint8), 'dig': np.full((H, W, 3), 7, np.uint8)}
    stacked = stack_streams(frames, ('dig', 'camera'), H, W)
    assert stacked.shape == (2, H, W, 3) and stacked[0, 0, 0, 0] == 7
    with pytest.raises(ValueError, match=r"missing \['dump'\]"):
        stack_streams(frames, ('camera', 'dig', 'dump'), H, W)
    with pytest.raises(ValueError, match=r"unexpected \['dig'\]"):
        stack_streams(frames, ('camera',), H, W)
    big = {'camera': np.full((480, 640, 3), 9, np.uint8)}
    with pytest.raises(ValueError, match=r"images\['camera'\].*480, 640"):
        stack_streams(big, ('camera',), H, W)
    assert stack_streams(big, ('camera',), H, W, resize=True).shape == (1, H, W, 3)
    assert prepare_image(big['camera'], 96, 128)[5, 5, 0] == 9


# --- checkpoint ---------------------------------------------------------------------------------------------

def test_round_trip_gives_bitwise_identical_actions(tmp_path):
    cfg = small_config()
    torch.manual_seed(0)
    model = build_act(cfg)
    norm = fitted_normalizer()
    path = save_checkpoint(tmp_path / 'sub' / 'policy.pt', model, norm, step=123, extra={'task': 'reach'})
    ckpt = load_checkpoint(path, expected=cfg)
    assert ckpt.step == 123 and ckpt.extra == {'task': 'reach'} and ckpt.config == cfg
    assert ckpt.revision == source_revision() and ckpt.revision
    assert not ckpt.model.training
    original = PolicyRunner(model, norm)
    loaded = PolicyRunner(ckpt.model, ckpt.normalizer)
    for joints, images in observations(cfg, 4):
        a1, c1 = original.step(joints, images)
        a2, c2 = loaded.step(joints, images)
        assert np.array_equal(a1, a2) and np.array_equal(c1, c2)
    assert a1.shape == (4,) and c1.shape == (K, 4)


def test_optimizer_state_round_trip_for_resume(tmp_path):
    cfg = small_config()
    model = build_act(cfg)
    opt = build_optimizer(model)
    state = torch.zeros(2, 4)
    images = torch.zeros(2, 2, 3, H, W)
    model.loss(state, images, torch.ones(2, K, 4))['loss'].backward()
    opt.step()
    path = save_checkpoint(tmp_path / 'p.pt', model, Normalizer.identity(4, 4), step=1, optimizer=opt)
    ckpt = load_checkpoint(path)
    resumed = build_optimizer(ckpt.model)
    resumed.load_state_dict(ckpt.optimizer_state)
    exp_avg = opt.state_dict()['state'][0]['exp_avg']
    torch.testing.assert_close(resumed.state_dict()['state'][0]['exp_avg'], exp_avg, rtol=0, atol=0)


@pytest.mark.parametrize('expected, field', [
    ({'image_streams': ['camera', 'dig', 'dump']}, 'image_streams'),
    ({'image_height': 96}, 'image_height'),
    ({'action_mode': 'joint'}, 'action_mode'),
    ({'state_dim': 6}, 'state_dim'),
])
def test_wrong_inputs_are_refused_naming_field_and_file(tmp_path, expected, field):
    path = save_checkpoint(tmp_path / 'reach.pt', build_act(small_config()), Normalizer.identity(4, 4))
    with pytest.raises(CheckpointError, match=rf'reach\.pt.*{field}: checkpoint has'):
        load_checkpoint(path, expected=expected)


def test_wrong_config_lists_every_mismatch(tmp_path):
    path = save_checkpoint(tmp_path / 'reach.pt', build_act(small_config()), Normalizer.identity(4, 4))
    other = small_config(image_streams=('camera',), image_width=64, hidden_dim=64)
    with pytest.raises(CheckpointError) as info:
        PolicyRunner.from_checkpoint(path, expected=other)
    message = str(info.value)
    assert 'reach.pt' in message and 'image_streams' in message and 'image_width' in message
    assert 'hidden_dim' not in message  # not an input: the checkpoint's own size is used
    load_checkpoint(path, expected=small_config(hidden_dim=64))  # fits
    with pytest.raises(ValueError, match='unknown PolicyConfig field'):
        load_checkpoint(path, expected={'streams': ['camera']})


def test_bad_files_are_refused(tmp_path):
    with pytest.raises(CheckpointError, match='not found'):
        load_checkpoint(tmp_path / 'none.pt')
    junk = tmp_path / 'junk.pt'
    junk.write_bytes(b'not a checkpoint')
    with pytest.raises(CheckpointError, match=r'junk\.pt.*cannot read'):
        load_checkpoint(junk)
    foreign = tmp_path / 'foreign.pt'
    torch.save({'weights': torch.zeros(2)}, foreign)
    with pytest.raises(CheckpointError, match=r'foreign\.pt.*not an ExACT policy checkpoint'):
        load_checkpoint(foreign)
    with pytest.raises(ValueError, match='normalizer dims'):
        save_checkpoint(tmp_path / 'x.pt', build_act(small_config()), Normalizer.identity(3, 4))
    with pytest.raises(ValueError, match=r'extra\.losses\[1\] is a ndarray'):
        save_checkpoint(tmp_path / 'x.pt', build_act(small_config()), Normalizer.identity(4, 4),
                        extra={'losses': [1.0, np.zeros(3)]})
    assert not (tmp_path / 'x.pt').exists()


def test_source_revision_never_fails(tmp_path, monkeypatch):
    assert source_revision(tmp_path) == 'unknown'  # not a repository
    monkeypatch.setenv('PATH', str(tmp_path))  # no git binary
    assert source_revision() == 'unknown'


# --- runner -------------------------------------------------------------------------------------------------

def test_runner_off_mode_queries_every_chunk_and_times_the_forward_pass():
    cfg = small_config(temporal_ensemble_mode='off')
    runner = PolicyRunner(build_act(cfg), fitted_normalizer())
    queried, results = [], []
    for joints, images in observations(cfg, 2 * K + 1):
        results.append(runner.step(joints, images))
        queried.append(runner.last_queried)
    assert queried == [t % K == 0 for t in range(2 * K + 1)]
    assert len(runner.forward_times_s) == 3 and runner.last_forward_s > 0
    for t, (action, chunk) in enumerate(results):
        np.testing.assert_array_equal(action, chunk[t % K])
    runner.reset()
    runner.step(*next(observations(cfg, 1)))
    assert runner.last_queried


def test_runner_ensembles_in_data_units():
    cfg = small_config(temporal_ensemble_m=0.2)
    norm = fitted_normalizer()
    runner = PolicyRunner(build_act(cfg), norm)
    reference = TemporalEnsembler(K, 0.2)
    for joints, images in observations(cfg, 7):
        chunk = runner.predict_chunk(joints, images)
        action, returned = runner.step(joints, images)
        np.testing.assert_array_equal(returned, chunk)
        np.testing.assert_allclose(action, reference.update(chunk), rtol=1e-12)
    assert np.abs(chunk - 8190).max() < 20 * 2000  # unnormalised around the valve neutral [counts]
    with pytest.raises(ValueError, match='joints'):
        runner.step(np.array([0.0, np.nan, 0.0, 0.0]), images)
    with pytest.raises(ValueError, match='missing'):
        runner.step(joints, {'camera': images['camera']})


def test_runner_bf16_channels_last_is_close_to_fp32():
    cfg = small_config()
    torch.manual_seed(1)
    model = build_act(cfg)
    norm = Normalizer.identity(4, 4)
    joints, images = next(observations(cfg, 1))
    ref = PolicyRunner(model, norm).predict_chunk(joints, images)
    fast = PolicyRunner(model, norm, autocast='bfloat16', channels_last=True).predict_chunk(joints, images)
    assert fast.dtype == np.float64 and fast.shape == (K, 4)
    assert np.abs(fast - ref).max() < 0.1 * max(1.0, np.abs(ref).max())
    assert model.backbone.channels_last


# --- dead-zone-compensated valve actions ---------------------------------------------------------------------

DZ = np.array([0.22, 0.14, 0.18, 0.2])


def test_effective_lever_round_trip_and_dead_zone():
    from exact.policy.normalize import MIN_EFFECTIVE, effective_lever, valve_counts

    lever = np.array([[0.0, 0.1, -0.1, 0.19], [0.3, -0.5, 1.0, -1.0], [0.25, -0.15, 0.9, -0.21]])
    counts = 8190 + 8190 * lever
    u = effective_lever(counts, DZ)
    assert np.all(np.abs(u) <= 1.0)
    np.testing.assert_array_equal(u[0], 0.0)  # inside the dead zone: no motion
    np.testing.assert_allclose(u[1], [(0.3 - 0.22) / 0.78, -(0.5 - 0.14) / 0.86, 1.0, -1.0])
    outside = np.abs(u) >= MIN_EFFECTIVE
    np.testing.assert_allclose(valve_counts(u, DZ)[outside], counts[outside])  # the inverse outside the dead zone
    np.testing.assert_array_equal(valve_counts(u, DZ)[~outside], 8190.0)
    # a small effective lever is commanded just past the dead zone, never inside it
    small = valve_counts(np.full(4, 0.05), DZ)
    assert np.all((small - 8190) / 8190 > DZ)
    assert np.all(valve_counts(np.full(4, MIN_EFFECTIVE / 2), DZ) == 8190.0)
    assert np.all(valve_counts(np.full(4, 5.0), DZ) == 16380.0) and np.all(valve_counts(-np.ones(4) * 9, DZ) == 0)


def test_normalizer_with_dead_zone_round_trip_and_errors():
    rng = np.random.default_rng(3)
    actions = 8190 + 8190 * rng.uniform(-1, 1, size=(300, 4))
    norm = Normalizer.fit(rng.normal(size=(300, 4)), actions, DZ)
    assert np.all(np.abs(norm.action_mean) < 1) and np.all(norm.action_std < 1)  # statistics of the lever
    y = norm.normalize_action(actions)
    from exact.policy.normalize import effective_lever

    moving = np.abs(effective_lever(actions, DZ)) >= 0.01
    np.testing.assert_allclose(norm.unnormalize_action(y)[moving], actions[moving], rtol=1e-9)
    again = Normalizer.from_dict(norm.to_dict())
    np.testing.assert_array_equal(again.action_dead_zone, DZ)
    assert 'action_dead_zone' not in fitted_normalizer().to_dict()
    with pytest.raises(ValueError, match='action_dead_zone'):
        Normalizer(norm.state_mean, norm.state_std, norm.action_mean, norm.action_std, np.array([0.2, 1.0, 0, 0]))
    with pytest.raises(ValueError, match='valve_dead_zone'):
        small_config(action_mode='joint', valve_dead_zone=(0.1, 0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match='valve_dead_zone'):
        small_config(valve_dead_zone=(0.1, 0.1))


def test_runner_averages_in_the_effective_lever():
    """Two overlapping chunks, 'still' and 'just past the dead zone': the ensemble moves the joint slowly, where
    an average of raw counts would sit inside the dead zone."""
    from exact.policy.normalize import effective_lever

    cfg = small_config(chunk_size=2, temporal_ensemble_m=0.0, valve_dead_zone=tuple(DZ))
    norm = Normalizer(np.zeros(4), np.ones(4), np.zeros(4), np.ones(4), DZ)
    model = build_act(cfg)
    with torch.no_grad():  # the model's output is its head's bias: set it per query
        model.action_head.weight.zero_()
        model.action_head.bias.zero_()
    runner = PolicyRunner(model, norm)
    obs = observations(cfg, 2)
    runner.step(*next(obs))
    with torch.no_grad():
        model.action_head.bias.fill_(0.2)
    out = runner.step(*next(obs))
    np.testing.assert_allclose(effective_lever(out.action, DZ), 0.1)  # mean of 0 and 0.2 in the lever space
    assert np.all((out.action - 8190) / 8190 > DZ)
    np.testing.assert_allclose(effective_lever(out.chunk, DZ), 0.2)
