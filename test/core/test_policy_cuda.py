"""device: cuda for training and inference (skipped where torch sees no GPU, e.g. CI): a short training on the GPU
writes a checkpoint that runs on the GPU and on the CPU with the same actions, and 'auto' numerics resolve there."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_train_dataset import frame, tiny_config, write_bags

from exact.policy.checkpoint import load_checkpoint
from exact.policy.inference import PolicyRunner
from exact.policy.training.train import train

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason='no CUDA device')


def test_training_and_inference_on_the_gpu(tmp_path):
    write_bags(tmp_path / 'bags')
    result = train(tiny_config(device='cuda'), 'reach', tmp_path / 'bags', tmp_path / 'run', steps=10,
                   val_every=5, progress=False, tensorboard=False)
    assert result.metrics['steps'] == 10 and np.isfinite(result.metrics['final']['loss'])
    ckpt = load_checkpoint(tmp_path / 'run' / 'checkpoint.pt')
    assert ckpt.config.device == 'cuda' and next(ckpt.model.parameters()).is_cuda
    gpu = PolicyRunner.from_checkpoint(tmp_path / 'run' / 'checkpoint.pt', autocast='none', resize=True)
    cpu = PolicyRunner.from_checkpoint(tmp_path / 'run' / 'checkpoint.pt', device='cpu', autocast='none',
                                       resize=True)
    assert gpu.device.type == 'cuda' and cpu.device.type == 'cpu'
    joints = np.array([0.1, 0.3, 1.2, 0.5])
    images = {'camera': frame(joints, 0)}
    np.testing.assert_allclose(gpu.predict_chunk(joints, images, decode=False),
                               cpu.predict_chunk(joints, images, decode=False), atol=1e-3)
    auto = PolicyRunner.from_checkpoint(tmp_path / 'run' / 'checkpoint.pt', autocast='auto', resize=True)
    mode, reason = auto.numerics
    assert mode in ('none', 'bfloat16') and 'CUDA bf16' in reason
