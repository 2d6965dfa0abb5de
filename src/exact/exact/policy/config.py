"""Configuration of the ACT policy: one frozen dataclass, loaded from YAML with ``exact.config``.

Two parameter files ship with the repository:

- ``params/policy/paper.yaml``: the ExACT paper (Table II: KL weight 10, chunk 30, 30000 steps, lr 1e-5;
  480x640 inputs) with the ACT sizes (hidden 512, 8 heads, feed-forward 3200, 4 encoder layers, 4 CVAE
  encoder layers, standard ResNet-18 widths).
- ``params/policy/cpu.yaml``: a small model that trains a ``reach`` policy in minutes on two CPU cores.

Fields are grouped as: inputs/outputs, transformer, CVAE and loss, backbone, optimisation, inference.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from exact.config import ConfigError, from_dict, load_dataclass, to_dict, write_yaml
from exact.constants import ENSEMBLE_MODES, N_JOINTS

#: Image streams the policy knows: the front camera and the dig-zone and dump-zone LiDAR elevation maps
#: (rendered as 3-channel images, as in the paper).
STREAM_NAMES: tuple[str, ...] = ('camera', 'dig', 'dump')
ACTION_MODES: tuple[str, ...] = ('valve', 'joint')
NORM_TYPES: tuple[str, ...] = ('group', 'batch', 'frozen_batch')
AUTOCAST_DTYPES: tuple[str, ...] = ('auto', 'none', 'bfloat16')
ACTIVATIONS: tuple[str, ...] = ('relu', 'gelu')
ACTION_LOSSES: tuple[str, ...] = ('l1', 'l2')

#: Fields that define what a trained policy consumes and produces: a checkpoint is only usable by a caller
#: whose inputs agree on all of them (see ``exact.policy.checkpoint``).
INPUT_FIELDS: tuple[str, ...] = ('image_streams', 'image_height', 'image_width', 'action_mode', 'state_dim',
                                 'action_dim', 'chunk_size')


@dataclass(frozen=True)
class PolicyConfig:
    """ACT policy (model, loss, optimisation and inference settings).

    Inputs and outputs:
        image_streams: Image inputs in the order they are tokenised, names from ``STREAM_NAMES``: 'camera'
            (front camera RGB), 'dig' and 'dump' (elevation maps of the dig and dump zones). The paper feeds the
            elevation maps only for tasks that dig and dump, so ``reach`` uses ('camera',) alone.
        image_height: Height every stream is resized to before the backbone [px]; >= 32.
        image_width: Width every stream is resized to before the backbone [px]; >= 32. The backbone has stride
            32, so each stream gives ceil(H/32) * ceil(W/32) tokens (480x640 -> 15x20 = 300).
        action_mode: 'valve' (actions are valve commands [counts], paper tasks reach and dig_dump) or 'joint'
            (actions are target joint positions [rad], task dig_dump_return).
        state_dim: Length of the joint-state input (swing, boom, stick, bucket positions [rad]).
        tip_input: Also feed the bucket tip position (x, y, z [m], base frame) computed from the joints by the
            machine's forward kinematics (``exact.policy.features``): no new information, but the same target
            (a cone top, a dump point) is one point in tip space while the demonstrations reach it with
            different joint combinations (bucket pitch varies by 0.3 rad between reach demonstrations).
            ``state_input_dim`` = state_dim + 3 then. The paper feeds the joints alone (False).
        action_dim: Length of one action (one value per joint).
        chunk_size: Number of future actions predicted per query (k in ACT; 30 steps = 3 s at 10 Hz).
        valve_dead_zone: Valve mode only: per-joint dead zone of the valves [fraction of full deflection], e.g.
            ``ValveMap.probe(plant).dead_zone()`` or the workbench's fitted model. Set, the policy learns and
            averages actions as the effective lever (dead zone removed) and commands through the dead-zone
            inverse (``exact.policy.normalize``); None (the paper, plain ACT) learns raw valve counts. Stored
            with the normalisation statistics in the checkpoint.
        drop_pauses: Train without the operator's pauses (``exact.policy.training.dataset.pause_steps``): runs of
            steps in which the action does not change (all levers released, or a joint target held) while the
            machine stands still, unless the run ends the episode. In a pause the state says nothing about when the
            operator goes on, so a policy that learned it can stall there for good. The trainer reports how many
            steps it dropped. False (the paper) trains on every step.
        final_hold_keep: Keep at most this many steps of each episode's final hold (the trailing still steps with
            the levers released, ``exact.policy.training.dataset.final_hold_start``); None (the paper) keeps all. The
            operator holds 2-3.5 s at the goal before the recording stops: every state near the goal then has
            many "released" samples, and a policy trained with them stops short of the goal.
        augment_shift: Training only: shift every image by a random offset of up to this many pixels per axis,
            edges repeated (``exact.policy.training.augment.random_shift``); 0 (the paper) trains on the frames as
            they are.
        augment_state_noise: Training only: std of Gaussian noise added to the normalised joint input (fractions
            of each joint's standard deviation; ``exact.policy.training.augment.state_noise``); 0 (the paper) adds none.

    Transformer:
        hidden_dim: Token width D of every transformer; a multiple of 4 (2D sine embedding) and of ``num_heads``.
        num_heads: Attention heads in every transformer layer.
        ff_dim: Width of the feed-forward block in every transformer layer.
        encoder_layers: Layers of the observation encoder.
        decoder_layers: Layers of the action decoder; all of them feed the head (see ``exact.policy.model.act``
            for why 1 reproduces the original ACT's effective computation).
        dropout: Dropout in attention and feed-forward blocks during training.
        pre_norm: True puts LayerNorm before attention/feed-forward (pre-norm, more stable for deep stacks);
            False is the DETR/ACT post-norm layout.
        activation: Non-linearity of the feed-forward blocks, 'relu' (ACT) or 'gelu'.

    CVAE and loss:
        use_vae: True trains the CVAE encoder (ACT); False drops it and always uses z = 0 (the ACT ablation).
        cvae_encoder_layers: Layers of the CVAE encoder over [CLS, joints, action chunk].
        latent_dim: Size of the style variable z.
        kl_weight: Weight beta of the KL term in the loss (ExACT Table II: 10).
        action_loss: Reconstruction loss of the action chunk: 'l1' (ACT, the paper) or 'l2' (mean squared). L1
            fits the conditional median of the demonstrated actions, L2 their mean. Where an operator feathers a
            lever (pushes, releases, pushes again) over the same states, the median of his valve commands is
            "released" and a policy trained with L1 stops there; the mean is the average valve opening, i.e. the
            average speed the operator moved at. Validation always reports L1.

    Backbone (ResNet-18 layout, BasicBlock, blocks per stage ``backbone_blocks``, stride 32 at the last stage):
        backbone_base_width: Channels of the stem and first stage; the stages use 1x, 2x, 4x, 8x of it
            (64 is the standard ResNet-18, so its last stage has 512 channels).
        backbone_blocks: BasicBlocks per stage (ResNet-18: 2, 2, 2, 2); four stages.
        backbone_norm: 'group' (GroupNorm, the default: there are no pretrained weights here and training
            from scratch with small batches suits GroupNorm; BatchNorm statistics of batch 8 are noisy, and a
            frozen BatchNorm only makes sense over pretrained statistics), 'batch' (trainable BatchNorm) or
            'frozen_batch' (BatchNorm with fixed statistics, as in ACT/DETR; requires ``backbone_weights``).
        norm_groups: GroupNorm groups per layer; must divide ``backbone_base_width``.
        backbone_weights: Path of a LOCAL state-dict file for the backbone (torchvision ResNet-18 key names,
            'fc.*' ignored); None trains from random initialisation. Nothing is ever downloaded.

    Optimisation (read by the trainer):
        lr: AdamW learning rate of the transformer and heads (ExACT Table II: 1e-5).
        backbone_lr: AdamW learning rate of the backbone; None uses ``lr``.
        weight_decay: AdamW weight decay.
        batch_size: Samples (observation + action chunk) per optimisation step.
        training_steps: Number of optimisation steps (ExACT Table II: 30000).
        grad_clip_norm: Clip the global gradient norm to this value; 0 disables clipping.
        seed: Seed of every random generator the trainer uses (initialisation, sampling, dropout).
        members: Trainings ``exact train`` runs (seeds seed .. seed + members - 1, into RUN/member_i) and that
            ``exact eval`` / ``act_policy`` then run as one policy, their chunks averaged
            (``exact.policy.inference.PolicyAverage``); 1 = one policy in RUN, as the paper.

    Inference:
        temporal_ensemble_m: Decay m of the ensemble weights w_i = exp(-m * i), i = 0 the oldest prediction: ACT's
            0.01 weighs older predictions (slightly) more; m < 0 weighs the newest more (-1: nearly the newest
            chunk alone, see the README's policy section for what this does to reach).
        temporal_ensemble_mode: 'ensemble' (query every step, average overlapping chunks) or 'off'
            (query every ``chunk_size`` steps and run each chunk open loop).
        device: torch device string of the model ('cpu', 'cuda', 'cuda:1', ...).
        inference_autocast: 'auto' (the default: bf16 only where the device computes it natively -- CPU flags
            amx_bf16 / avx512_bf16, a CUDA device with bf16 -- and a timing at start finds it >= 20 % faster; fp32
            elsewhere, ``exact.policy.runtime.resolve_autocast``), 'none' (fp32) or 'bfloat16' (torch.autocast).
        channels_last: Keep the backbone in channels-last memory format (``build_act`` and ``PolicyRunner``;
            faster convolutions on CPU, same results up to rounding).
    """

    # inputs and outputs
    image_streams: tuple[str, ...] = ('camera',)
    image_height: int = 480
    image_width: int = 640
    action_mode: str = 'valve'
    state_dim: int = N_JOINTS
    tip_input: bool = False
    action_dim: int = N_JOINTS
    chunk_size: int = 30
    valve_dead_zone: tuple[float, ...] | None = None
    drop_pauses: bool = False
    final_hold_keep: int | None = None
    augment_shift: int = 0
    augment_state_noise: float = 0.0
    # transformer
    hidden_dim: int = 512
    num_heads: int = 8
    ff_dim: int = 3200
    encoder_layers: int = 4
    decoder_layers: int = 1
    dropout: float = 0.1
    pre_norm: bool = False
    activation: str = 'relu'
    # CVAE and loss
    use_vae: bool = True
    cvae_encoder_layers: int = 4
    latent_dim: int = 32
    kl_weight: float = 10.0
    action_loss: str = 'l1'
    # backbone
    backbone_base_width: int = 64
    backbone_blocks: tuple[int, ...] = (2, 2, 2, 2)
    backbone_norm: str = 'group'
    norm_groups: int = 32
    backbone_weights: str | None = None
    # optimisation
    lr: float = 1e-5
    backbone_lr: float | None = None
    weight_decay: float = 1e-4
    batch_size: int = 8
    training_steps: int = 30000
    grad_clip_norm: float = 0.0
    seed: int = 0
    members: int = 1
    # inference
    temporal_ensemble_m: float = 0.01
    temporal_ensemble_mode: str = 'ensemble'
    device: str = 'cpu'
    inference_autocast: str = 'auto'
    channels_last: bool = False

    def __post_init__(self) -> None:
        streams = tuple(self.image_streams)
        object.__setattr__(self, 'image_streams', streams)
        object.__setattr__(self, 'backbone_blocks', tuple(self.backbone_blocks))
        if not streams:
            raise ValueError('image_streams: at least one stream is needed')
        for name in streams:
            if name not in STREAM_NAMES:
                raise ValueError(f'image_streams: unknown stream {name!r}; known: {list(STREAM_NAMES)}')
        if len(set(streams)) != len(streams):
            raise ValueError(f'image_streams: duplicate stream in {list(streams)}')
        for name in ('image_height', 'image_width'):
            if getattr(self, name) < 32:
                raise ValueError(f'{name}: must be >= 32 (backbone stride), got {getattr(self, name)}')
        _choice('action_mode', self.action_mode, ACTION_MODES)
        if self.valve_dead_zone is not None:
            dz = tuple(float(v) for v in self.valve_dead_zone)
            object.__setattr__(self, 'valve_dead_zone', dz)
            if self.action_mode != 'valve':
                raise ValueError(f'valve_dead_zone: only for action_mode valve, not {self.action_mode!r}')
            if len(dz) != self.action_dim or not all(0.0 <= v < 1.0 for v in dz):
                raise ValueError(f'valve_dead_zone: expected {self.action_dim} fractions in [0, 1), got {list(dz)}')
        if self.tip_input and self.state_dim != N_JOINTS:
            raise ValueError(f'tip_input: needs the {N_JOINTS} joints of the excavator as state (state_dim '
                             f'{N_JOINTS}), got {self.state_dim}')
        if self.final_hold_keep is not None and self.final_hold_keep < 1:
            raise ValueError(f'final_hold_keep: must be >= 1 step or null, got {self.final_hold_keep}')
        if self.augment_shift < 0 or self.augment_shift >= min(self.image_height, self.image_width) // 2:
            raise ValueError(f'augment_shift: must be in [0, {min(self.image_height, self.image_width) // 2}) px, '
                             f'got {self.augment_shift}')
        if not 0.0 <= self.augment_state_noise < 10.0:
            raise ValueError(f'augment_state_noise: must be in [0, 10) (normalised units), got '
                             f'{self.augment_state_noise}')
        for name in ('state_dim', 'action_dim', 'chunk_size', 'members', 'hidden_dim', 'num_heads', 'ff_dim',
                     'encoder_layers', 'decoder_layers', 'cvae_encoder_layers', 'latent_dim',
                     'backbone_base_width', 'norm_groups', 'batch_size', 'training_steps'):
            if getattr(self, name) < 1:
                raise ValueError(f'{name}: must be >= 1, got {getattr(self, name)}')
        if self.hidden_dim % 4:
            raise ValueError(f'hidden_dim: must be a multiple of 4 (2D sine embedding), got {self.hidden_dim}')
        if self.hidden_dim % self.num_heads:
            raise ValueError(f'hidden_dim: {self.hidden_dim} is not divisible by num_heads {self.num_heads}')
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f'dropout: must be in [0, 1), got {self.dropout}')
        _choice('activation', self.activation, ACTIVATIONS)
        _choice('action_loss', self.action_loss, ACTION_LOSSES)
        if self.kl_weight < 0:
            raise ValueError(f'kl_weight: must be >= 0, got {self.kl_weight}')
        if len(self.backbone_blocks) != 4 or min(self.backbone_blocks) < 1:
            raise ValueError(f'backbone_blocks: four stages of >= 1 block, got {list(self.backbone_blocks)}')
        _choice('backbone_norm', self.backbone_norm, NORM_TYPES)
        if self.backbone_norm == 'group' and self.backbone_base_width % self.norm_groups:
            raise ValueError(f'norm_groups: {self.norm_groups} does not divide backbone_base_width '
                             f'{self.backbone_base_width}')
        if self.backbone_norm == 'frozen_batch' and self.backbone_weights is None:
            raise ValueError('backbone_norm: frozen_batch keeps BatchNorm statistics fixed and needs '
                             'backbone_weights (a local file) to take them from')
        if self.lr <= 0:
            raise ValueError(f'lr: must be > 0, got {self.lr}')
        if self.backbone_lr is not None and self.backbone_lr < 0:
            raise ValueError(f'backbone_lr: must be >= 0 or null, got {self.backbone_lr}')
        if self.weight_decay < 0:
            raise ValueError(f'weight_decay: must be >= 0, got {self.weight_decay}')
        if self.grad_clip_norm < 0:
            raise ValueError(f'grad_clip_norm: must be >= 0 (0 = off), got {self.grad_clip_norm}')
        if not math.isfinite(self.temporal_ensemble_m) or abs(self.temporal_ensemble_m) * (self.chunk_size - 1) > 700:
            raise ValueError(f'temporal_ensemble_m: must be finite with |m| * (chunk_size - 1) <= 700, got '
                             f'{self.temporal_ensemble_m}')
        _choice('temporal_ensemble_mode', self.temporal_ensemble_mode, ENSEMBLE_MODES)
        _choice('inference_autocast', self.inference_autocast, AUTOCAST_DTYPES)
        if not self.device:
            raise ValueError('device: empty device string')

    @property
    def state_input_dim(self) -> int:
        """Length of the state vector the model takes (joints, plus the tip position with ``tip_input``)."""
        return self.state_dim + (3 if self.tip_input else 0)

    @property
    def num_streams(self) -> int:
        """Number of image streams."""
        return len(self.image_streams)

    @property
    def tokens_per_stream(self) -> int:
        """Image tokens per stream after the stride-32 backbone."""
        return _ceil_div(self.image_height, 32) * _ceil_div(self.image_width, 32)

    def replace(self, **changes: Any) -> PolicyConfig:
        """Copy with some fields changed (checks run again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """YAML-safe mapping of all fields (tuples become lists)."""
        return to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = 'policy') -> PolicyConfig:
        """Build from a mapping; unknown keys and failed checks raise ``ConfigError`` naming ``where``."""
        return from_dict(cls, data, where)


def load_policy_config(path: str | Path, section: str | None = None) -> PolicyConfig:
    """Load a ``PolicyConfig`` from YAML ``path`` (optionally one top-level ``section``)."""
    return load_dataclass(PolicyConfig, path, section)


def save_policy_config(path: str | Path, config: PolicyConfig) -> None:
    """Write ``config`` as YAML (all fields)."""
    write_yaml(path, config.to_dict())


def _choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f'{name}: {value!r} is not one of {list(allowed)}')


def _ceil_div(a: int, b: int) -> int:
    return -(-a // b)


__all__ = ['ACTION_MODES', 'INPUT_FIELDS', 'STREAM_NAMES', 'ConfigError', 'PolicyConfig', 'load_policy_config',
           'save_policy_config']
