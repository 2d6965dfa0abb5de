"""Closed-loop use of a trained ACT policy: model + normaliser + temporal ensembler behind one ``step`` call.

    runner = PolicyRunner.from_checkpoint('policy.pt', expected={'image_streams': ['camera']})
    runner.reset()                                  # start of an episode
    action, chunk = runner.step(joints, {'camera': rgb})

``step`` takes the joint positions (state_dim,) [rad] and one H x W x 3 uint8 image per stream, queries the
model when the ensembler needs a chunk (every step in 'ensemble' mode, every chunk_size steps in 'off' mode)
and returns the action to execute now (action_dim,) and the chunk (chunk_size, action_dim), both in data units
([counts] for valve mode, [rad] for joint mode; not clamped: limits belong to the safety layer).
The model runs under ``torch.no_grad()`` in eval mode, optionally with bf16 autocast and channels-last.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch

from exact.policy.checkpoint import load_checkpoint
from exact.policy.config import INPUT_FIELDS, PolicyConfig
from exact.policy.execution import TemporalEnsembler
from exact.policy.features import state_input
from exact.policy.model.act import ACT
from exact.policy.normalize import Normalizer, images_to_tensor, stack_streams


class PolicyStep(NamedTuple):
    """Result of ``PolicyRunner.step`` (unpacks as ``action, chunk``)."""

    action: np.ndarray  # (A,) action to execute now, data units
    chunk: np.ndarray  # (K, A) chunk predicted at this step; in 'off' mode between queries the running chunk


class PolicyRunner:
    """Runs an ACT model step by step.

    Args:
        model: Trained model; moved to ``device``, set to eval and to the memory format here (in place).
        normalizer: Statistics the model was trained with.
        ensembler: Temporal ensembler; default from the model config (``temporal_ensemble_m`` and ``_mode``).
        device: Torch device; default ``model.config.device``.
        autocast: 'none' or 'bfloat16'; default ``model.config.inference_autocast``.
        channels_last: Channels-last backbone; default ``model.config.channels_last``.
        resize: Resize images of another size to the model's (area interpolation) instead of raising.

    Attributes:
        last_forward_s: Duration of the last model forward pass [s] (None before the first).
        forward_times_s: All forward durations since construction [s].
        last_queried: Whether the last ``step`` ran the model.
    """

    def __init__(self, model: ACT, normalizer: Normalizer, ensembler: TemporalEnsembler | None = None,
                 device: str | None = None, autocast: str | None = None, channels_last: bool | None = None,
                 resize: bool = False) -> None:
        config = model.config
        if normalizer.state_dim != config.state_input_dim or normalizer.action_dim != config.action_dim:
            raise ValueError(f'PolicyRunner: normalizer dims ({normalizer.state_dim}, {normalizer.action_dim}) do '
                             f'not match the model ({config.state_input_dim}, {config.action_dim})')
        self.config: PolicyConfig = config
        self.device = torch.device(device or config.device)
        self.autocast = autocast or config.inference_autocast
        if self.autocast not in ('none', 'bfloat16'):
            raise ValueError(f'autocast: {self.autocast!r} is not one of [\'none\', \'bfloat16\']')
        self.model = model.to(self.device).eval()
        self.model.set_channels_last(config.channels_last if channels_last is None else channels_last)
        self.normalizer = normalizer
        self.ensembler = ensembler or TemporalEnsembler(config.chunk_size, config.temporal_ensemble_m,
                                                        config.temporal_ensemble_mode)
        if self.ensembler.chunk_size != config.chunk_size:
            raise ValueError(f'PolicyRunner: ensembler chunk_size {self.ensembler.chunk_size} != model chunk_size '
                             f'{config.chunk_size}')
        self.resize = resize
        self.last_forward_s: float | None = None
        self.forward_times_s: list[float] = []
        self.last_queried = False
        self._chunk: np.ndarray | None = None

    @classmethod
    def from_checkpoint(cls, path: str | Path, expected: PolicyConfig | Mapping[str, Any] | None = None,
                        device: str | None = None, **kwargs: Any) -> PolicyRunner:
        """Load ``path`` (checked against ``expected``) and wrap it; ``kwargs`` go to the constructor."""
        ckpt = load_checkpoint(path, expected=expected, device=device)
        return cls(ckpt.model, ckpt.normalizer, device=device, **kwargs)

    def reset(self) -> None:
        """Start of an episode: forget the ensembler's predictions."""
        self.ensembler.reset()
        self._chunk = None
        self.last_queried = False

    def step(self, joints: np.ndarray, images: Mapping[str, np.ndarray]) -> PolicyStep:
        """One control step: joints (state_dim,) [rad], images {stream: H x W x 3 uint8} -> action, chunk."""
        self.last_queried = self.ensembler.needs_query()
        norm = self.normalizer
        if self.last_queried:
            space = self.predict_chunk(joints, images, decode=False)
            self._chunk = norm.decode_action(space)
            action = self.ensembler.update(space)  # averaged in the action space (effective lever with a dead zone)
        else:
            self._check_joints(joints)
            action = self.ensembler.update(None)
        return PolicyStep(norm.decode_action(action), self._chunk.copy())

    def predict_chunk(self, joints: np.ndarray, images: Mapping[str, np.ndarray], decode: bool = True) -> np.ndarray:
        """Run the model once (no ensembling): -> chunk (chunk_size, action_dim) in data units.

        ``decode=False``: in the action space the model averages in (``Normalizer.unstandardize_action``).
        """
        cfg = self.config
        joints = self._check_joints(joints)
        frames = stack_streams(images, cfg.image_streams, cfg.image_height, cfg.image_width, self.resize)
        x = self.normalizer.normalize_state(state_input(joints, cfg))  # joints (+ tip): exact.policy.features
        state = torch.as_tensor(x, dtype=torch.float32)[None]  # (1, S)
        pixels = images_to_tensor(frames)[None]  # (1, N, 3, H, W)
        state, pixels = state.to(self.device), pixels.to(self.device)
        if self.autocast == 'bfloat16':
            ctx = torch.autocast(device_type=self.device.type, dtype=torch.bfloat16)
        else:
            ctx = contextlib.nullcontext()
        self.model.eval()
        start = time.perf_counter()
        with torch.no_grad(), ctx:
            chunk = self.model(state, pixels).actions  # (1, K, A) normalised, float32
        if self.device.type == 'cuda':
            torch.cuda.synchronize(self.device)
        self.last_forward_s = time.perf_counter() - start
        self.forward_times_s.append(self.last_forward_s)
        chunk = self.normalizer.unstandardize_action(chunk[0].to('cpu', torch.float64).numpy())  # (K, A)
        return self.normalizer.decode_action(chunk) if decode else chunk

    def _check_joints(self, joints: np.ndarray) -> np.ndarray:
        joints = np.asarray(joints, dtype=np.float64)
        if joints.shape != (self.config.state_dim,) or not np.all(np.isfinite(joints)):
            raise ValueError(f'joints: expected {self.config.state_dim} finite values [rad], got {joints!r}')
        return joints


#: Config fields every member of a ``PolicyAverage`` must share (what it sees and outputs: ``INPUT_FIELDS``, and how
#: its actions are decoded).
AVERAGE_SHARED: tuple[str, ...] = (*INPUT_FIELDS, 'valve_dead_zone')


class PolicyAverage(PolicyRunner):
    """Several trained policies of the same task run as one: each step's chunk is the mean of the members' chunks
    in the action space (the effective lever where they learned that), then ensembled and decoded once.

    Trainings from 7 demonstrations differ a lot from one run to the next (reach: 0 to 13 of the same 20 starts);
    averaging their chunks cancels what each run got wrong on its own. Members' normalisation statistics may
    differ (each is applied to its own model); what they consume and output (``AVERAGE_SHARED``) must not.

    Args:
        members: PolicyRunners of the members (their ensemblers are not used).
        ensembler: As ``PolicyRunner``; default from the first member's config.
    """

    def __init__(self, members: list[PolicyRunner], ensembler: TemporalEnsembler | None = None) -> None:
        if not members:
            raise ValueError('PolicyAverage: no members')
        first = members[0]
        for i, m in enumerate(members[1:], 1):
            diffs = [f'{f}: {getattr(first.config, f)!r} vs {getattr(m.config, f)!r}' for f in AVERAGE_SHARED
                     if getattr(first.config, f) != getattr(m.config, f)]
            if diffs:
                raise ValueError(f'PolicyAverage: member {i} differs from member 0: ' + '; '.join(diffs))
        self.members = list(members)
        super().__init__(first.model, first.normalizer, ensembler=ensembler, device=str(first.device),
                         autocast=first.autocast, resize=first.resize)

    @classmethod
    def from_checkpoints(cls, paths: list[str | Path], expected: PolicyConfig | Mapping[str, Any] | None = None,
                         device: str | None = None, **kwargs: Any) -> PolicyAverage:
        """Load every checkpoint of ``paths`` (each checked against ``expected``); ``kwargs`` go to each member."""
        return cls([PolicyRunner.from_checkpoint(p, expected=expected, device=device, **kwargs) for p in paths])

    def predict_chunk(self, joints: np.ndarray, images: Mapping[str, np.ndarray], decode: bool = True) -> np.ndarray:
        start = time.perf_counter()
        chunk = np.mean([m.predict_chunk(joints, images, decode=False) for m in self.members], axis=0)  # (K, A)
        self.last_forward_s = time.perf_counter() - start
        self.forward_times_s.append(self.last_forward_s)
        return self.normalizer.decode_action(chunk) if decode else chunk
