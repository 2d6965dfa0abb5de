"""``tip_input``: the policy's state is the joints plus the bucket tip from forward kinematics, the same in training
(EpisodeDataset) and at inference (PolicyRunner), with the statistics fitted on and stored for that vector."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from exact.config import ConfigError
from exact.constants import NEUTRAL
from exact.machine import kinematics
from exact.machine.params import load_excavator
from exact.policy.checkpoint import load_checkpoint, save_checkpoint
from exact.policy.config import PolicyConfig
from exact.policy.features import state_input
from exact.policy.inference import PolicyRunner
from exact.policy.model.act import build_act
from exact.policy.training.dataset import EpisodeArrays, EpisodeDataset

torch.set_num_threads(1)


def tiny(**changes) -> PolicyConfig:
    return PolicyConfig(**{**dict(image_height=32, image_width=32, chunk_size=5, hidden_dim=32, num_heads=4,
                                  ff_dim=64, encoder_layers=1, decoder_layers=1, cvae_encoder_layers=1,
                                  backbone_base_width=8, norm_groups=4, backbone_blocks=(1, 1, 1, 1), dropout=0.0,
                                  valve_dead_zone=(0.2, 0.15, 0.18, 0.2), inference_autocast='none'), **changes})


def episode(seed: int, steps: int = 40) -> EpisodeArrays:
    rng = np.random.default_rng(seed)
    q = np.array([-0.4, 0.5, 1.4, 0.6]) + np.cumsum(rng.normal(0, 0.02, (steps, 4)), axis=0)
    valve = NEUTRAL + rng.integers(-4000, 4000, (steps, 4)).astype(np.float64)
    images = rng.integers(0, 255, (steps, 1, 32, 32, 3), dtype=np.uint8)
    return EpisodeArrays(Path(f'episode_{seed:03d}'), q, valve, images, ('camera',))


def test_state_input_appends_the_forward_kinematics_tip():
    q = np.array([[-0.43, 0.49, 1.47, 0.5], [0.3, 0.8, 1.7, 1.1]])
    assert state_input(q, tiny()) is not None and np.array_equal(state_input(q, tiny()), q)
    x = state_input(q, tiny(tip_input=True))
    assert x.shape == (2, 7) and tiny(tip_input=True).state_input_dim == 7 and tiny().state_input_dim == 4
    np.testing.assert_array_equal(x[:, :4], q)
    np.testing.assert_allclose(x[:, 4:], kinematics.bucket_tip(load_excavator(), q))
    np.testing.assert_allclose(state_input(q[1], tiny(tip_input=True)), x[1])  # one state as a batch row
    # a reach demonstration's end is 6-7 m out and below the cab: the tip really is in metres, not radians
    assert 5.0 < np.hypot(x[0, 4], x[0, 5]) < 9.0
    with pytest.raises(ValueError, match='joints: expected 4 values'):
        state_input(np.zeros(3), tiny(tip_input=True))
    with pytest.raises((ValueError, ConfigError), match='tip_input: needs the 4 joints'):
        PolicyConfig(state_dim=3, action_dim=3, tip_input=True)


def test_training_and_inference_see_the_same_tip_features(tmp_path):
    cfg = tiny(tip_input=True)
    ds = EpisodeDataset([episode(0), episode(1)], cfg)
    assert ds.normalizer.state_dim == 7
    ep = ds.episodes[0]
    raw = ds._state[:len(ep)].numpy() * ds.normalizer.state_std + ds.normalizer.state_mean  # un-normalised
    np.testing.assert_allclose(raw[:, 4:], kinematics.bucket_tip(load_excavator(), ep.joints), atol=1e-4)
    torch.manual_seed(0)
    model = build_act(cfg)
    batch = ds.batch(np.arange(8))
    from exact.policy.normalize import images_to_tensor

    out = model(batch['state'], images_to_tensor(batch['images']), batch['actions'], batch['action_is_pad'])
    assert out.actions.shape == (8, 5, 4)
    # the runner computes the same features from the joints alone: its chunk equals the model on the dataset row
    runner = PolicyRunner(model, ds.normalizer)
    chunk = runner.predict_chunk(ep.joints[3], {'camera': ep.images[3, 0]}, decode=False)
    model.eval()
    with torch.no_grad():
        direct = model(ds._state[3:4], images_to_tensor(ds._images[3:4])).actions[0].double().numpy()
    np.testing.assert_allclose(chunk, ds.normalizer.unstandardize_action(direct), rtol=1e-5, atol=1e-6)
    # checkpoint round trip: same actions; a joints-only model cannot take these statistics
    path = save_checkpoint(tmp_path / 'tip.pt', model, ds.normalizer, extra={'task': 'reach'})
    again = PolicyRunner.from_checkpoint(path)
    assert load_checkpoint(path).config.tip_input
    np.testing.assert_allclose(again.predict_chunk(ep.joints[3], {'camera': ep.images[3, 0]}, decode=False), chunk,
                               rtol=1e-6, atol=1e-9)
    with pytest.raises(ValueError, match=r'normalizer dims \(7, 4\) do not match the model \(4, 4\)'):
        PolicyRunner(build_act(tiny()), ds.normalizer)
