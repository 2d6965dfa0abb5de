"""Image backbone: a ResNet-18-style CNN (BasicBlock, stride 32) and a 1x1 projection to the token width.

The layout follows torchvision's ResNet-18 (stem 7x7/2 + max-pool 3x3/2, four stages of BasicBlocks with
strides 1, 2, 2, 2) so a torchvision ``resnet18`` state dict loads into ``ResNetBody`` when the widths are
standard (base 64) and the norm is BatchNorm. The base width is configurable so the CPU configuration can be
small. Weights are random or come from a LOCAL file; nothing is downloaded.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import torch
from torch import nn

from exact.policy.config import PolicyConfig

NormFactory = Callable[[int], nn.Module]


class FrozenBatchNorm2d(nn.Module):
    """BatchNorm2d with fixed statistics and affine parameters (DETR/ACT), for pretrained weights."""

    def __init__(self, channels: int, eps: float = 1e-5) -> None:
        super().__init__()
        self.eps = eps
        self.register_buffer('weight', torch.ones(channels))
        self.register_buffer('bias', torch.zeros(channels))
        self.register_buffer('running_mean', torch.zeros(channels))
        self.register_buffer('running_var', torch.ones(channels))

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        state_dict.pop(prefix + 'num_batches_tracked', None)  # BatchNorm2d files carry it; nothing to load
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        scale = self.weight * (self.running_var + self.eps).rsqrt()  # (C,)
        shift = self.bias - self.running_mean * scale  # (C,)
        return x * scale[None, :, None, None] + shift[None, :, None, None]


def make_norm(kind: str, groups: int) -> NormFactory:
    """Factory ``channels -> norm layer`` for 'group', 'batch' or 'frozen_batch'."""
    if kind == 'group':
        return lambda channels: nn.GroupNorm(min(groups, channels), channels)
    if kind == 'batch':
        return nn.BatchNorm2d
    if kind == 'frozen_batch':
        return FrozenBatchNorm2d
    raise ValueError(f'unknown norm {kind!r}')


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with a residual connection (ResNet-18/34 block)."""

    def __init__(self, in_channels: int, channels: int, stride: int, norm: NormFactory) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, channels, 3, stride=stride, padding=1, bias=False)
        self.bn1 = norm(channels)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(channels, channels, 3, stride=1, padding=1, bias=False)
        self.bn2 = norm(channels)
        self.downsample: nn.Module | None = None
        if stride != 1 or in_channels != channels:
            self.downsample = nn.Sequential(nn.Conv2d(in_channels, channels, 1, stride=stride, bias=False),
                                            norm(channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (N, Cin, H, W) -> (N, C, H/s, W/s)
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNetBody(nn.Module):
    """ResNet trunk without pooling and classifier: (N, 3, H, W) -> (N, 8*base, ceil(H/32), ceil(W/32))."""

    def __init__(self, base_width: int = 64, blocks: tuple[int, ...] = (2, 2, 2, 2),
                 norm: NormFactory = nn.BatchNorm2d) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, base_width, 7, stride=2, padding=3, bias=False)
        self.bn1 = norm(base_width)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        stages = []
        in_channels = base_width
        for index, count in enumerate(blocks):
            channels = base_width * 2 ** index
            stride = 1 if index == 0 else 2
            layers = [BasicBlock(in_channels, channels, stride, norm)]
            layers += [BasicBlock(channels, channels, 1, norm) for _ in range(count - 1)]
            stages.append(nn.Sequential(*layers))
            in_channels = channels
        self.layer1, self.layer2, self.layer3, self.layer4 = stages
        self.out_channels = in_channels
        self._init_weights()

    def _init_weights(self) -> None:
        for module in self.modules():
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, mode='fan_out', nonlinearity='relu')
            elif isinstance(module, (nn.BatchNorm2d, nn.GroupNorm)):
                nn.init.ones_(module.weight)
                nn.init.zeros_(module.bias)
        # zero-init the last norm of each residual branch: every block starts as identity (Goyal et al. 2017),
        # which helps training from scratch
        for module in self.modules():
            if isinstance(module, BasicBlock) and isinstance(module.bn2, (nn.BatchNorm2d, nn.GroupNorm)):
                nn.init.zeros_(module.bn2.weight)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))  # (N, C, H/4, W/4)
        x = self.layer1(x)  # (N, C, H/4, W/4)
        x = self.layer2(x)  # (N, 2C, H/8, W/8)
        x = self.layer3(x)  # (N, 4C, H/16, W/16)
        return self.layer4(x)  # (N, 8C, H/32, W/32)


class Backbone(nn.Module):
    """ResNet body followed by a 1x1 convolution to the transformer width: (N, 3, H, W) -> (N, D, h, w)."""

    def __init__(self, body: ResNetBody, hidden_dim: int) -> None:
        super().__init__()
        self.body = body
        self.proj = nn.Conv2d(body.out_channels, hidden_dim, 1)
        self.channels_last = False

    def forward(self, images: torch.Tensor) -> torch.Tensor:  # (N, 3, H, W)
        if self.channels_last:
            images = images.contiguous(memory_format=torch.channels_last)
        return self.proj(self.body(images))  # (N, D, h, w)


def load_body_weights(body: ResNetBody, path: str | Path) -> None:
    """Load a LOCAL state-dict file into ``body``; 'fc.*' keys (a classifier) are ignored.

    Accepts a plain state dict or a mapping with 'state_dict' or 'model'. Raises ``ValueError`` naming the file
    and the missing/unexpected keys or mismatched shapes.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'{path}: backbone weight file not found (weights are never downloaded)')
    try:
        state = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as exc:  # torch raises many types for bad files
        raise ValueError(f'{path}: cannot read backbone weights: {exc}') from exc
    for key in ('state_dict', 'model'):
        if isinstance(state, dict) and key in state and isinstance(state[key], dict):
            state = state[key]
    if not isinstance(state, dict):
        raise ValueError(f'{path}: expected a state dict, got {type(state).__name__}')
    state = {k: v for k, v in state.items() if not k.startswith('fc.')}
    own = body.state_dict()
    if any(isinstance(m, FrozenBatchNorm2d) for m in body.modules()):
        state = {k: v for k, v in state.items() if not k.endswith('num_batches_tracked')}
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = sorted(k for k in set(own) & set(state) if tuple(own[k].shape) != tuple(state[k].shape))
    if missing or unexpected or shapes:
        raise ValueError(f'{path}: backbone weights do not fit (check backbone_base_width/backbone_norm): '
                         f'missing {missing[:5]}{"..." if len(missing) > 5 else ""}, '
                         f'unexpected {unexpected[:5]}{"..." if len(unexpected) > 5 else ""}, '
                         f'wrong shape {shapes[:5]}')
    body.load_state_dict(state, strict=True)


def build_backbone(config: PolicyConfig, load_weights: bool = True) -> Backbone:
    """Backbone of ``config``: random init, or ``config.backbone_weights`` loaded into the ResNet body.

    ``load_weights=False`` skips the weight file (used when a checkpoint supplies all weights).
    """
    norm = make_norm(config.backbone_norm, config.norm_groups)
    body = ResNetBody(config.backbone_base_width, config.backbone_blocks, norm)
    if load_weights and config.backbone_weights is not None:
        load_body_weights(body, config.backbone_weights)
    return Backbone(body, config.hidden_dim)
