"""Normalisation of policy inputs and outputs, and image preparation.

Joints and actions: per-dimension mean and standard deviation over the training set (std clipped at
``MIN_STD`` = 1e-2 so a joint that never moves does not blow up), stored with the checkpoint. Works on numpy
arrays and torch tensors alike.

Images: uint8 H x W x 3 -> float in [0, 1] -> (x - IMAGE_MEAN) / IMAGE_STD per channel, channels first.
IMAGE_MEAN = IMAGE_STD = 0.5 maps [0, 1] to [-1, 1]; ImageNet constants would only matter with ImageNet
weights, which are not available here. The same constants are used for the camera and the elevation maps.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import torch

from exact.io.images import preprocess_image

#: Smallest standard deviation used for a joint or action dimension [same unit as the data].
MIN_STD: float = 1e-2
#: Per-channel image normalisation (R, G, B) applied after scaling uint8 to [0, 1].
IMAGE_MEAN: tuple[float, float, float] = (0.5, 0.5, 0.5)
IMAGE_STD: tuple[float, float, float] = (0.5, 0.5, 0.5)

ArrayT = TypeVar('ArrayT', np.ndarray, torch.Tensor)


@dataclass(frozen=True)
class Normalizer:
    """Per-dimension statistics of joint states and actions (units of the data: [rad], [counts]).

    Attributes:
        state_mean: (state_dim,) mean joint state.
        state_std: (state_dim,) standard deviation, >= MIN_STD.
        action_mean: (action_dim,) mean action.
        action_std: (action_dim,) standard deviation, >= MIN_STD.
    """

    state_mean: np.ndarray
    state_std: np.ndarray
    action_mean: np.ndarray
    action_std: np.ndarray

    def __post_init__(self) -> None:
        for name in ('state_mean', 'state_std', 'action_mean', 'action_std'):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.ndim != 1 or value.size == 0:
                raise ValueError(f'Normalizer.{name}: expected a 1-D array, got shape {value.shape}')
            if not np.all(np.isfinite(value)):
                raise ValueError(f'Normalizer.{name}: non-finite values {value.tolist()}')
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        for kind in ('state', 'action'):
            mean, std = getattr(self, f'{kind}_mean'), getattr(self, f'{kind}_std')
            if mean.shape != std.shape:
                raise ValueError(f'Normalizer: {kind}_mean {mean.shape} and {kind}_std {std.shape} differ')
            if np.any(std < MIN_STD * (1 - 1e-9)):
                raise ValueError(f'Normalizer.{kind}_std: values below {MIN_STD}: {std.tolist()}')

    @classmethod
    def fit(cls, states: np.ndarray | Sequence[np.ndarray], actions: np.ndarray | Sequence[np.ndarray]) -> Normalizer:
        """Statistics over all samples: states (N, S) and actions (N, A), or lists of per-episode arrays."""
        states = _stack(states, 'states')
        actions = _stack(actions, 'actions')
        return cls(states.mean(axis=0), np.maximum(states.std(axis=0), MIN_STD),
                   actions.mean(axis=0), np.maximum(actions.std(axis=0), MIN_STD))

    @classmethod
    def identity(cls, state_dim: int, action_dim: int) -> Normalizer:
        """Mean 0, std 1 (no normalisation); for tests and untrained models."""
        return cls(np.zeros(state_dim), np.ones(state_dim), np.zeros(action_dim), np.ones(action_dim))

    @property
    def state_dim(self) -> int:
        return int(self.state_mean.shape[0])

    @property
    def action_dim(self) -> int:
        return int(self.action_mean.shape[0])

    def normalize_state(self, state: ArrayT) -> ArrayT:
        """(..., S) -> (..., S) normalised."""
        return (state - _like(self.state_mean, state)) / _like(self.state_std, state)

    def normalize_action(self, action: ArrayT) -> ArrayT:
        """(..., A) -> (..., A) normalised."""
        return (action - _like(self.action_mean, action)) / _like(self.action_std, action)

    def unnormalize_action(self, action: ArrayT) -> ArrayT:
        """(..., A) normalised -> (..., A) in data units ([counts] or [rad])."""
        return action * _like(self.action_std, action) + _like(self.action_mean, action)

    def to_dict(self) -> dict[str, list[float]]:
        """Plain lists (for checkpoints and YAML)."""
        return {'state_mean': self.state_mean.tolist(), 'state_std': self.state_std.tolist(),
                'action_mean': self.action_mean.tolist(), 'action_std': self.action_std.tolist()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = 'normalizer') -> Normalizer:
        """Inverse of ``to_dict``; missing or unknown keys raise ``ValueError`` naming ``where``."""
        keys = {'state_mean', 'state_std', 'action_mean', 'action_std'}
        if set(data) != keys:
            raise ValueError(f'{where}: expected keys {sorted(keys)}, got {sorted(data)}')
        try:
            return cls(**{k: np.asarray(data[k], dtype=np.float64) for k in keys})
        except ValueError as exc:
            raise ValueError(f'{where}: {exc}') from exc


#: Check an H x W x 3 uint8 image and resize it to (height, width) with area interpolation (no-op if equal): the
#: one image preprocessing of ExACT, shared with the camera_preprocessor node (torch-free, in exact.io.images).
prepare_image = preprocess_image


def images_to_tensor(images: np.ndarray | torch.Tensor) -> torch.Tensor:
    """uint8 (..., H, W, 3) -> normalised float32 (..., 3, H, W) with IMAGE_MEAN / IMAGE_STD."""
    x = torch.as_tensor(images)
    if x.dtype != torch.uint8 or x.dim() < 3 or x.shape[-1] != 3:
        raise ValueError(f'images: expected uint8 (..., H, W, 3), got {x.dtype} {tuple(x.shape)}')
    x = x.movedim(-1, -3).float().div_(255.0)  # (..., 3, H, W) in [0, 1]
    mean = torch.tensor(IMAGE_MEAN, dtype=x.dtype, device=x.device)[:, None, None]
    std = torch.tensor(IMAGE_STD, dtype=x.dtype, device=x.device)[:, None, None]
    return (x - mean) / std


def stack_streams(images: Mapping[str, np.ndarray], streams: Sequence[str], height: int, width: int,
                  resize: bool = False) -> np.ndarray:
    """Stream dict {name: H x W x 3 uint8} -> (N, height, width, 3) uint8 in the order of ``streams``.

    Missing or unexpected streams and wrong sizes (without ``resize``) raise ``ValueError`` naming the stream.
    """
    missing = [s for s in streams if s not in images]
    extra = sorted(set(images) - set(streams))
    if missing or extra:
        raise ValueError(f'images: policy expects streams {list(streams)}; missing {missing}, unexpected {extra}')
    out = []
    for name in streams:
        image = np.asarray(images[name])
        if resize:
            image = prepare_image(image, height, width, f'images[{name!r}]')
        elif image.shape != (height, width, 3) or image.dtype != np.uint8:
            raise ValueError(f'images[{name!r}]: expected uint8 ({height}, {width}, 3), got {image.dtype} '
                             f'{image.shape} (resize it, or pass resize=True)')
        out.append(image)
    return np.stack(out)


def _stack(arrays: np.ndarray | Sequence[np.ndarray], name: str) -> np.ndarray:
    if isinstance(arrays, np.ndarray):
        data = arrays
    else:
        if len(arrays) == 0:
            raise ValueError(f'{name}: no data')
        data = np.concatenate([np.asarray(a, dtype=np.float64) for a in arrays], axis=0)
    data = np.asarray(data, dtype=np.float64)
    if data.ndim != 2 or data.shape[0] == 0:
        raise ValueError(f'{name}: expected a non-empty (N, dim) array, got shape {data.shape}')
    if not np.all(np.isfinite(data)):
        raise ValueError(f'{name}: non-finite values in the training data')
    return data


def _like(value: np.ndarray, ref: ArrayT) -> ArrayT:
    if isinstance(ref, torch.Tensor):
        return torch.tensor(value, dtype=ref.dtype, device=ref.device)  # a copy: the statistics are read-only
    return value.astype(np.result_type(ref.dtype, np.float32), copy=False)
