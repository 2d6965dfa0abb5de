"""Training-time augmentation: random image shifts and joint-input noise (exact.policy.training.augment)."""

from __future__ import annotations

import pytest
import torch

from exact.policy.config import PolicyConfig
from exact.policy.training.augment import random_shift, state_noise

torch.set_num_threads(1)


def test_random_shift_moves_each_image_by_whole_pixels_within_pad():
    b, n, c, h, w, pad = 6, 3, 3, 10, 14, 3
    # every pixel value encodes its (row, col): a shift is read back exactly from the result
    rows = torch.arange(h, dtype=torch.float32)[:, None].expand(h, w)
    cols = torch.arange(w, dtype=torch.float32)[None, :].expand(h, w)
    img = (rows * 100 + cols)[None, None, None].expand(b, n, c, h, w).clone()
    g = torch.Generator().manual_seed(1)
    out = random_shift(img, pad, g)
    assert out.shape == img.shape and out.dtype == img.dtype
    shifts = set()
    for i in range(b):
        for j in range(n):
            centre = out[i, j, 0, h // 2, w // 2]
            dy, dx = int(centre // 100) - h // 2, int(centre % 100) - w // 2
            assert abs(dy) <= pad and abs(dx) <= pad
            shifts.add((dy, dx))
            # interior (away from the replicated border) is the source moved by (dy, dx), all channels alike
            inner = out[i, j, :, pad:h - pad, pad:w - pad]
            src = img[i, j, :, pad + dy:h - pad + dy, pad + dx:w - pad + dx]
            assert torch.equal(inner, src)
            # the border repeats the edge: values stay inside the image's range
            assert float(out[i, j].min()) >= 0 and float(out[i, j].max()) <= (h - 1) * 100 + w - 1
    assert len(shifts) > 1  # samples and streams get their own offsets


def test_random_shift_zero_pad_is_identity_and_bad_input_is_named():
    img = torch.rand(2, 1, 3, 8, 8)
    assert random_shift(img, 0) is img
    with pytest.raises(ValueError, match='random_shift: expected'):
        random_shift(img[0], 2)
    with pytest.raises(ValueError, match='pad must be >= 0'):
        random_shift(img, -1)


def test_state_noise_has_the_asked_spread_and_leaves_zero_alone():
    state = torch.zeros(20000, 4)
    g = torch.Generator().manual_seed(0)
    noisy = state_noise(state, 0.1, g)
    assert abs(float(noisy.std()) - 0.1) < 0.005 and abs(float(noisy.mean())) < 0.005
    assert state_noise(state, 0.0) is state
    with pytest.raises(ValueError, match='std must be >= 0'):
        state_noise(state, -0.1)


def test_config_checks_augmentation_ranges():
    PolicyConfig(image_height=64, image_width=64, augment_shift=4, augment_state_noise=0.1)
    with pytest.raises(ValueError, match='augment_shift'):
        PolicyConfig(image_height=64, image_width=64, augment_shift=32)
    with pytest.raises(ValueError, match='augment_shift'):
        PolicyConfig(image_height=64, image_width=64, augment_shift=-1)
    with pytest.raises(ValueError, match='augment_state_noise'):
        PolicyConfig(image_height=64, image_width=64, augment_state_noise=-0.5)
