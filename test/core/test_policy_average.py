"""PolicyAverage: several trainings run as one policy (chunks averaged in the action space)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from exact.constants import NEUTRAL
from exact.policy.checkpoint import save_checkpoint
from exact.policy.config import PolicyConfig
from exact.policy.inference import PolicyAverage, PolicyRunner
from exact.policy.model.act import build_act
from exact.policy.normalize import Normalizer

torch.set_num_threads(1)

DZ = (0.2, 0.15, 0.18, 0.2)


def member(seed: int, **changes) -> PolicyRunner:
    cfg = PolicyConfig(**{**dict(image_height=32, image_width=32, chunk_size=5, hidden_dim=32, num_heads=4,
                                 ff_dim=64, encoder_layers=1, decoder_layers=1, cvae_encoder_layers=1,
                                 backbone_base_width=8, norm_groups=4, backbone_blocks=(1, 1, 1, 1), dropout=0.0,
                                 valve_dead_zone=DZ, inference_autocast='none'), **changes})
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    norm = Normalizer.fit([rng.normal(size=(40, 4))], [NEUTRAL + 3000 * rng.normal(size=(40, 4))],
                          cfg.valve_dead_zone)
    return PolicyRunner(build_act(cfg), norm)


def test_average_is_the_mean_of_the_members_chunks_in_the_action_space(tmp_path):
    members = [member(0), member(1), member(2)]
    avg = PolicyAverage(members)
    joints = np.array([0.1, 0.4, 1.2, 0.6])
    images = {'camera': np.random.default_rng(0).integers(0, 255, (32, 32, 3), dtype=np.uint8)}
    each = [m.predict_chunk(joints, images, decode=False) for m in members]
    assert not np.allclose(each[0], each[1])  # the members really differ
    np.testing.assert_allclose(avg.predict_chunk(joints, images, decode=False), np.mean(each, axis=0))
    # decoded once, after averaging (not the mean of decoded counts: the dead-zone inverse is not linear)
    np.testing.assert_allclose(avg.predict_chunk(joints, images), members[0].normalizer.decode_action(
        np.mean(each, axis=0)))
    avg.reset()
    action, chunk = avg.step(joints, images)
    assert action.shape == (4,) and chunk.shape == (5, 4) and avg.last_queried
    # from checkpoints, as exact eval would load them
    paths = []
    for i, m in enumerate(members):
        paths.append(tmp_path / f'm{i}.pt')
        save_checkpoint(paths[-1], m.model, m.normalizer, extra={'task': 'reach'})
    loaded = PolicyAverage.from_checkpoints(paths)
    np.testing.assert_allclose(loaded.predict_chunk(joints, images, decode=False), np.mean(each, axis=0),
                               rtol=1e-6, atol=1e-9)


def test_members_must_see_and_output_the_same():
    with pytest.raises(ValueError, match='member 1 differs.*chunk_size: 5 vs 6'):
        PolicyAverage([member(0), member(1, chunk_size=6)])
    with pytest.raises(ValueError, match='valve_dead_zone'):
        PolicyAverage([member(0), member(1, valve_dead_zone=(0.1, 0.1, 0.1, 0.1))])
    with pytest.raises(ValueError, match='no members'):
        PolicyAverage([])
