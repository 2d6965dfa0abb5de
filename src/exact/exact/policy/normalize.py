"""Normalisation of policy inputs and outputs, and image preparation.

Joints and actions: per-dimension mean and standard deviation over the training set (std clipped at
``MIN_STD`` = 1e-2 so a joint that never moves does not blow up), stored with the checkpoint. Works on numpy
arrays and torch tensors alike.

Valve actions across the dead zone (``action_dead_zone``, optional): a valve spool does nothing until it is
pushed past its dead zone d (a fraction of full deflection per joint), so raw counts are a poor space to regress
and average in: the mean of "neutral" and "just past the dead zone" lies inside the dead zone and the joint
stands still. With a dead zone set, actions are learned, ensembled and averaged as the *effective lever*
u = sign(l) * max(0, |l| - d) / (1 - d), with l = (counts - 8190) / 8190 (u is proportional to the steady joint
speed), and executed through the dead-zone inverse l = sign(u) * (d + |u| * (1 - d)) (|u| below
``MIN_EFFECTIVE`` gives neutral): the classic dead-zone compensation of hydraulic servo control.

Images: uint8 H x W x 3 -> float in [0, 1] -> (x - IMAGE_MEAN) / IMAGE_STD per channel, channels first.
IMAGE_MEAN = IMAGE_STD = 0.5 maps [0, 1] to [-1, 1]; ImageNet constants would only matter with ImageNet
weights, which are not available here. The same constants are used for the camera and the elevation maps.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
import torch

from exact.constants import NEUTRAL, VALVE_MAX, VALVE_MIN
from exact.io.images import preprocess_image

#: Smallest standard deviation used for a joint or action dimension [same unit as the data].
MIN_STD: float = 1e-2
#: Per-channel image normalisation (R, G, B) applied after scaling uint8 to [0, 1].
IMAGE_MEAN: tuple[float, float, float] = (0.5, 0.5, 0.5)
IMAGE_STD: tuple[float, float, float] = (0.5, 0.5, 0.5)
#: Effective lever below which a dead-zone-compensated action is executed as neutral (no creeping at rest).
MIN_EFFECTIVE: float = 0.001

ArrayT = TypeVar('ArrayT', np.ndarray, torch.Tensor)


@dataclass(frozen=True)
class Normalizer:
    """Per-dimension statistics of joint states and actions (units of the data: [rad], [counts]).

    Attributes:
        state_mean: (state_dim,) mean joint state.
        state_std: (state_dim,) standard deviation, >= MIN_STD.
        action_mean: (action_dim,) mean action.
        action_std: (action_dim,) standard deviation, >= MIN_STD.
        action_dead_zone: (action_dim,) valve dead zones [fraction of full deflection, 0 <= d < 1], or None.
            Set: ``action_mean`` / ``action_std`` are statistics of the effective lever (see the module
            docstring), and the model's outputs are effective levers; None: of the raw actions.
        valve_decoder: Valve counts for the training plant (..., A) -> counts for the machine at hand, applied last
            by ``decode_action`` (``exact.policy.decoding.MachineDecoding``); None: the training plant's counts.
            Not stored with the statistics.
    """

    state_mean: np.ndarray
    state_std: np.ndarray
    action_mean: np.ndarray
    action_std: np.ndarray
    action_dead_zone: np.ndarray | None = None
    valve_decoder: Callable[[np.ndarray], np.ndarray] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.action_dead_zone is not None:
            dz = np.asarray(self.action_dead_zone, dtype=np.float64)
            if dz.shape != np.shape(self.action_mean) or not np.all((dz >= 0) & (dz < 1)):
                raise ValueError(f'Normalizer.action_dead_zone: expected {np.shape(self.action_mean)} fractions in '
                                 f'[0, 1), got {dz.tolist()}')
            dz.setflags(write=False)
            object.__setattr__(self, 'action_dead_zone', dz)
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
    def fit(cls, states: np.ndarray | Sequence[np.ndarray], actions: np.ndarray | Sequence[np.ndarray],
            dead_zone: Sequence[float] | np.ndarray | None = None) -> Normalizer:
        """Statistics over all samples: states (N, S) and actions (N, A), or lists of per-episode arrays.

        ``dead_zone``: valve dead zones (A,) [fraction]: the action statistics are taken of the effective lever.
        """
        states = _stack(states, 'states')
        actions = _stack(actions, 'actions')
        if dead_zone is not None:
            actions = effective_lever(actions, np.asarray(dead_zone, dtype=np.float64))
        return cls(states.mean(axis=0), np.maximum(states.std(axis=0), MIN_STD),
                   actions.mean(axis=0), np.maximum(actions.std(axis=0), MIN_STD),
                   None if dead_zone is None else np.asarray(dead_zone, dtype=np.float64))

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
        """(..., A) in data units -> (..., A) normalised (through the effective lever if a dead zone is set)."""
        return self.standardize_action(self.encode_action(action))

    def unnormalize_action(self, action: ArrayT) -> ArrayT:
        """(..., A) normalised -> (..., A) in data units ([counts] or [rad])."""
        return self.decode_action(self.unstandardize_action(action))

    def standardize_action(self, action: ArrayT) -> ArrayT:
        """(..., A) in the action space (effective lever or data units) -> normalised."""
        return (action - _like(self.action_mean, action)) / _like(self.action_std, action)

    def unstandardize_action(self, action: ArrayT) -> ArrayT:
        """(..., A) normalised -> the action space the policy averages in (effective lever or data units)."""
        return action * _like(self.action_std, action) + _like(self.action_mean, action)

    def encode_action(self, action: ArrayT) -> ArrayT:
        """Data units -> action space: counts -> effective lever with a dead zone, else unchanged."""
        if self.action_dead_zone is None:
            return action
        if isinstance(action, torch.Tensor):
            return torch.as_tensor(effective_lever(action.detach().cpu().double().numpy(), self.action_dead_zone),
                                   dtype=action.dtype, device=action.device)
        return effective_lever(action, self.action_dead_zone)

    def decode_action(self, action: ArrayT) -> ArrayT:
        """Action space -> data units: effective lever -> counts with a dead zone, else unchanged; then through
        ``valve_decoder`` when one is set."""
        if self.action_dead_zone is None and self.valve_decoder is None:
            return action
        if isinstance(action, torch.Tensor):
            return torch.as_tensor(self.decode_action(action.detach().cpu().double().numpy()), dtype=action.dtype,
                                   device=action.device)
        counts = action if self.action_dead_zone is None else valve_counts(action, self.action_dead_zone)
        return counts if self.valve_decoder is None else self.valve_decoder(counts)

    def to_dict(self) -> dict[str, Any]:
        """Plain lists (for checkpoints and YAML); ``action_dead_zone`` only when set."""
        out: dict[str, Any] = {'state_mean': self.state_mean.tolist(), 'state_std': self.state_std.tolist(),
                               'action_mean': self.action_mean.tolist(), 'action_std': self.action_std.tolist()}
        if self.action_dead_zone is not None:
            out['action_dead_zone'] = self.action_dead_zone.tolist()
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = 'normalizer') -> Normalizer:
        """Inverse of ``to_dict``; missing or unknown keys raise ``ValueError`` naming ``where``."""
        keys = {'state_mean', 'state_std', 'action_mean', 'action_std'}
        given = set(data) - {'action_dead_zone'}
        if given != keys:
            raise ValueError(f'{where}: expected keys {sorted(keys)} (and optionally action_dead_zone), got '
                             f'{sorted(data)}')
        try:
            dz = data.get('action_dead_zone')
            return cls(**{k: np.asarray(data[k], dtype=np.float64) for k in keys},
                       action_dead_zone=None if dz is None else np.asarray(dz, dtype=np.float64))
        except ValueError as exc:
            raise ValueError(f'{where}: {exc}') from exc


def effective_lever(counts: np.ndarray, dead_zone: np.ndarray) -> np.ndarray:
    """Valve counts (..., A) -> effective lever u in [-1, 1]: 0 inside the dead zone, +-1 at full command."""
    lever = (np.asarray(counts, dtype=np.float64) - NEUTRAL) / NEUTRAL
    dz = np.asarray(dead_zone, dtype=np.float64)
    return np.sign(lever) * np.clip((np.abs(lever) - dz) / (1.0 - dz), 0.0, 1.0)


def valve_counts(effective: np.ndarray, dead_zone: np.ndarray) -> np.ndarray:
    """Effective lever (..., A) -> valve counts: just past the dead zone for small |u|, neutral below MIN_EFFECTIVE."""
    u = np.clip(np.asarray(effective, dtype=np.float64), -1.0, 1.0)
    dz = np.asarray(dead_zone, dtype=np.float64)
    lever = np.where(np.abs(u) < MIN_EFFECTIVE, 0.0, np.sign(u) * (dz + np.abs(u) * (1.0 - dz)))
    return np.clip(NEUTRAL + NEUTRAL * lever, VALVE_MIN, VALVE_MAX)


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
