"""Closed-loop use of a trained ACT policy: model + normaliser + temporal ensembler behind one ``step`` call.

    runner = PolicyRunner.from_checkpoint('policy.pt', expected={'image_streams': ['camera']})
    runner.reset()                                  # start of an episode
    action, chunk = runner.step(joints, {'camera': rgb})

``step`` takes the joint positions (state_dim,) [rad] and one H x W x 3 uint8 image per stream, queries the
model when the ensembler needs a chunk (every step in 'ensemble' mode, every chunk_size steps in 'off' mode)
and returns the action to execute now (action_dim,) and the chunk (chunk_size, action_dim), both in data units
([counts] for valve mode, [rad] for joint mode; not clamped: limits belong to the safety layer).
The model runs on an engine of ``exact.policy.runtime`` (torch eager under ``no_grad`` with the numeric mode the
machine runs fastest, or onnxruntime on an ONNX export); an exported policy directory (``exact export``) loads with
``exact.policy.export.load_policy``, which also takes checkpoints and runs.
"""

from __future__ import annotations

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
from exact.policy.runtime import Engine, PolicyGraph, build_engine


class PolicyStep(NamedTuple):
    """Result of ``PolicyRunner.step`` (unpacks as ``action, chunk``)."""

    action: np.ndarray  # (A,) action to execute now, data units
    chunk: np.ndarray  # (K, A) chunk predicted at this step; in 'off' mode between queries the running chunk


class PolicyRunner:
    """Runs an ACT policy step by step on one engine (``exact.policy.runtime``: torch eager or onnxruntime).

    Args:
        model: Trained model (moved to ``device`` and set to eval here, in place); None with ``engine``.
        normalizer: Statistics the model was trained with.
        ensembler: Temporal ensembler; default from the model config (``temporal_ensemble_m`` and ``_mode``).
        device: Torch device; default ``model.config.device``.
        autocast: 'auto', 'none' or 'bfloat16'; default ``model.config.inference_autocast`` ('auto' is resolved
            by ``exact.policy.runtime.resolve_autocast``; the choice and its reason are in ``numerics``).
        channels_last: Channels-last backbone; default ``model.config.channels_last``.
        resize: Resize images of another size to the engine's input size (area interpolation) instead of raising.
        backend: 'torch' (the reference) or 'onnxruntime' (the model exported in memory at construction).
        input_size: (H, W) of the images the engine takes; a whole multiple of the model's size is area-resized
            inside the graph (``PolicyGraph``). Default: the model's size.
        threads: onnxruntime intra-op threads (torch uses ``torch.set_num_threads``).
        engine: A ready engine instead of ``model`` (e.g. an exported policy, ``exact.policy.export``); then
            ``config`` is required.
        config: The policy configuration (default ``model.config``).

    Attributes:
        numerics: (mode, reason) of the engine's numeric mode.
        last_forward_s: Duration of the last model forward pass [s] (None before the first).
        forward_times_s: All forward durations since construction [s].
        last_queried: Whether the last ``step`` ran the model.
    """

    def __init__(self, model: ACT | None, normalizer: Normalizer, ensembler: TemporalEnsembler | None = None,
                 device: str | None = None, autocast: str | None = None, channels_last: bool | None = None,
                 resize: bool = False, backend: str = 'torch', input_size: tuple[int, int] | None = None,
                 threads: int | None = None, engine: Engine | None = None,
                 config: PolicyConfig | None = None) -> None:
        if (model is None) == (engine is None):
            raise ValueError('PolicyRunner: give a model or an engine (not both)')
        config = config or model.config
        if normalizer.state_dim != config.state_input_dim or normalizer.action_dim != config.action_dim:
            raise ValueError(f'PolicyRunner: normalizer dims ({normalizer.state_dim}, {normalizer.action_dim}) do '
                             f'not match the model ({config.state_input_dim}, {config.action_dim})')
        self.config: PolicyConfig = config
        self.device = torch.device(device or config.device)
        self.model = model
        if engine is None:
            graph = PolicyGraph(model.eval(), input_size)
            engine = build_engine(backend, graph, self.device, autocast or config.inference_autocast,
                                  config.channels_last if channels_last is None else channels_last, threads)
        self.engine = engine
        self.input_hw = tuple(getattr(engine, 'input_hw', None) or input_size
                              or (config.image_height, config.image_width))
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

    @property
    def numerics(self) -> tuple[str, str]:
        """(numeric mode, why) of the engine, e.g. ('none', 'auto: fp32 (CPU has neither amx_bf16 ...)')."""
        return self.engine.numerics, getattr(self.engine, 'reason', '')

    @property
    def autocast(self) -> str:
        return self.engine.numerics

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
        state, pixels = self.graph_inputs(joints, images)
        start = time.perf_counter()
        chunk = self.engine(state, pixels)  # (K, A) normalised
        self.last_forward_s = time.perf_counter() - start
        self.forward_times_s.append(self.last_forward_s)
        chunk = self.normalizer.unstandardize_action(chunk)  # (K, A)
        return self.normalizer.decode_action(chunk) if decode else chunk

    def graph_inputs(self, joints: np.ndarray, images: Mapping[str, np.ndarray]) -> tuple[np.ndarray, torch.Tensor]:
        """What the engine is fed: normalised state (1, S) float32 and images (1, N, 3, H, W) float32."""
        cfg = self.config
        joints = self._check_joints(joints)
        frames = stack_streams(images, cfg.image_streams, *self.input_hw, self.resize)
        x = self.normalizer.normalize_state(state_input(joints, cfg))  # joints (+ tip): exact.policy.features
        return np.asarray(x, dtype=np.float32)[None], images_to_tensor(frames)[None]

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
        super().__init__(None, first.normalizer, ensembler=ensembler, device=str(first.device), resize=first.resize,
                         engine=first.engine, config=first.config)
        self.model = first.model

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
