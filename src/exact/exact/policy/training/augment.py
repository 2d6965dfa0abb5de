"""Training-time augmentation of the policy's inputs (``PolicyConfig.augment_shift`` / ``augment_state_noise``).

With 7 training episodes a policy can tell every training frame apart by its pixels and its joints, and fit the
action to the frame instead of to where the bucket is: training L1 keeps falling while the held-out L1 rises, and
in closed loop a start pose between the demonstrations gets actions of whichever demonstration it looks most
like. Two standard remedies, both only while training (evaluation and inference see the inputs unchanged):

- ``random_shift``: every image stream of every sample moved by a random whole-pixel offset of up to ``pad`` px
  in each direction, the border repeated (DrQ, Kostrikov et al. 2020; the random crop of Diffusion Policy).
  Small shifts keep what the image shows (the cone, the bucket, the soil) but break pixel-exact memorisation.
- ``state_noise``: Gaussian noise of ``std`` (in normalised joint units, i.e. fractions of each joint's standard
  deviation over the training data) added to the joint input, so the policy also sees states a little off the
  demonstrated path with the demonstrated action: it learns to steer back instead of needing the exact path.
  The action chunk is not changed (the targets stay the operator's).

Both draw from torch's global generator, which the trainer seeds per step: runs stay reproducible.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def random_shift(images: torch.Tensor, pad: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """Shift each image by a random offset in [-pad, pad] px per axis, edges replicated.

    Args:
        images: (B, N, C, H, W) float images (B samples of N streams); each (sample, stream) gets its own offset.
        pad: Largest shift [px]; 0 returns ``images`` unchanged.
        generator: torch generator for the offsets (None: the global one).

    Returns:
        (B, N, C, H, W) shifted images, same dtype and device.
    """
    if images.dim() != 5:
        raise ValueError(f'random_shift: expected (B, N, C, H, W) images, got shape {tuple(images.shape)}')
    if pad < 0:
        raise ValueError(f'random_shift: pad must be >= 0, got {pad}')
    if pad == 0:
        return images
    b, n, c, h, w = images.shape
    flat = images.reshape(b * n, c, h, w)
    padded = F.pad(flat, (pad, pad, pad, pad), mode='replicate')  # (BN, C, H + 2p, W + 2p)
    # crop window origin per image in [0, 2 pad]: a gather over rows then columns (whole pixels, exact)
    off = torch.randint(0, 2 * pad + 1, (b * n, 2), generator=generator, device=images.device)
    rows = off[:, 0:1] + torch.arange(h, device=images.device)  # (BN, H)
    cols = off[:, 1:2] + torch.arange(w, device=images.device)  # (BN, W)
    out = padded.gather(2, rows[:, None, :, None].expand(-1, c, -1, w + 2 * pad))
    out = out.gather(3, cols[:, None, None, :].expand(-1, c, h, -1))
    return out.reshape(b, n, c, h, w)


def state_noise(state: torch.Tensor, std: float, generator: torch.Generator | None = None) -> torch.Tensor:
    """``state`` plus Gaussian noise of ``std`` (normalised units); 0 returns ``state`` unchanged."""
    if std < 0:
        raise ValueError(f'state_noise: std must be >= 0, got {std}')
    if std == 0:
        return state
    noise = torch.randn(state.shape, generator=generator, device=state.device, dtype=state.dtype)
    return state + std * noise
