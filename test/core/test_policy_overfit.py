"""A small ACT model overfits one short synthetic episode (the whole training path works end to end)."""

import numpy as np
import pytest
import torch

from exact.policy.config import PolicyConfig
from exact.policy.model.act import build_act, build_optimizer, masked_l1
from exact.policy.normalize import Normalizer, images_to_tensor
from exact.policy.training.chunks import make_chunks

torch.set_num_threads(1)

T, K, H, W = 60, 10, 32, 48


def synthetic_episode(seed: int = 0):
    """60 steps: smooth joints [rad], smooth valve-like actions [counts], images correlated with the joints."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / T
    joints = np.stack([0.8 * t, 0.3 * np.sin(2 * np.pi * t), 0.2 * np.cos(3 * t), 0.5 * t ** 2], axis=1)
    actions = 8190 + 1000 * np.stack([np.cos(2 * np.pi * t), np.sin(np.pi * t), t, 0.5 * np.sin(4 * t)], axis=1)
    patterns = rng.normal(size=(4, H, W, 3))
    z = (joints - joints.mean(0)) / joints.std(0)
    images = 128 + 60 * np.einsum('tj,jhwc->thwc', z, patterns) + rng.normal(0, 5, size=(T, H, W, 3))
    return joints, actions, np.clip(images, 0, 255).astype(np.uint8)


def test_make_chunks_pads_the_episode_end():
    actions = np.arange(12.0).reshape(6, 2)
    chunks, is_pad = make_chunks(actions, 4, pad_value=-1.0)
    assert chunks.shape == (6, 4, 2) and is_pad.shape == (6, 4)
    np.testing.assert_array_equal(chunks[1], actions[1:5])
    np.testing.assert_array_equal(is_pad[4], [False, False, True, True])
    np.testing.assert_array_equal(chunks[4, 2:], -1.0)
    np.testing.assert_array_equal(chunks[4, :2], actions[4:6])
    with pytest.raises(ValueError, match='actions'):
        make_chunks(np.zeros(5), 3)


def test_small_model_overfits_one_episode():
    torch.manual_seed(0)
    joints, actions, images = synthetic_episode()
    norm = Normalizer.fit(joints, actions)
    state = torch.tensor(norm.normalize_state(joints), dtype=torch.float32)  # (T, 4)
    target = norm.normalize_action(actions)  # (T, 4)
    chunks, is_pad = make_chunks(target, K)  # chunk of step i: actions i .. i+K-1, padded past the end
    chunks = torch.tensor(chunks, dtype=torch.float32)  # (T, K, 4)
    is_pad = torch.tensor(is_pad)  # (T, K)
    pixels = images_to_tensor(images)[:, None]  # (T, 1, 3, H, W)
    cfg = PolicyConfig(image_height=H, image_width=W, chunk_size=K, hidden_dim=64, num_heads=4, ff_dim=128,
                       encoder_layers=1, decoder_layers=1, cvae_encoder_layers=1, backbone_base_width=8,
                       norm_groups=4, dropout=0.0, lr=1e-3, kl_weight=10.0)
    model = build_act(cfg)
    optimizer = build_optimizer(model)
    steps = 200
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: 1.0 - 0.9 * s / steps)
    generator = torch.Generator().manual_seed(0)

    def inference_l1() -> float:
        model.eval()
        with torch.no_grad():
            return masked_l1(model(state, pixels).actions, chunks, is_pad).item()  # z = 0

    start_l1 = inference_l1()
    model.train()
    for _ in range(steps):
        idx = torch.randperm(T, generator=generator)[:30]
        loss = model.loss(state[idx], pixels[idx], chunks[idx], is_pad[idx])['loss']
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        scheduler.step()
    final_l1 = inference_l1()
    assert start_l1 > 0.3
    assert final_l1 < 0.05, f'normalised L1 {final_l1:.4f} after {steps} steps (start {start_l1:.4f})'


@pytest.mark.parametrize('loss, expected', [('l1', 0.0), ('l2', 0.4)])
def test_l1_learns_the_median_l2_the_mean_of_a_feathered_lever(loss, expected):
    """One observation, the lever released in 60 % of the samples and pushed (1.0) in 40 %: L1 learns 'released'
    (the median: a policy that stops), L2 the average opening 0.4 (the operator's average speed)."""
    torch.manual_seed(0)
    cfg = PolicyConfig(image_height=32, image_width=32, chunk_size=4, hidden_dim=32, num_heads=4, ff_dim=64,
                       encoder_layers=1, decoder_layers=1, backbone_base_width=8, norm_groups=4, dropout=0.0,
                       lr=3e-3, use_vae=False, action_loss=loss)
    model = build_act(cfg)
    optimizer = build_optimizer(model)
    n = 20
    state = torch.zeros(n, 4)
    pixels = torch.zeros(n, 1, 3, 32, 32)
    chunks = torch.zeros(n, 4, 4)
    chunks[:8] = 1.0  # 8 of 20 samples: pushed
    for _ in range(300):
        loss_value = model.loss(state, pixels, chunks)['loss']
        optimizer.zero_grad()
        loss_value.backward()
        optimizer.step()
    model.eval()
    with torch.no_grad():
        pred = model(state[:1], pixels[:1]).actions
    assert float((pred - expected).abs().max()) < 0.08, f'{loss}: predicted {pred.mean().item():.3f}'
