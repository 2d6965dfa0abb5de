"""Checkpoint files of the ACT policy: weights, configuration, normalisation, provenance and resume state.

One ``torch.save`` file holding only tensors and plain Python values, so it loads with
``torch.load(weights_only=True)`` (no pickled code is executed)::

    format: 'exact-act-1'
    config: PolicyConfig as a dict
    model: state dict (CPU tensors)
    normalizer: Normalizer.to_dict()
    step: optimisation steps done
    optimizer: optimizer state dict or None (for resuming)
    revision: 'git describe --always --dirty' of the source tree, or 'unknown'
    saved_at: UTC time, ISO 8601
    extra: caller's plain-data mapping (e.g. task, episodes used, losses)

``load_checkpoint(path, expected=...)`` rebuilds the model and refuses a checkpoint whose inputs (image streams,
resolution, action mode, state/action dims, chunk size) differ from what the caller feeds, naming every
mismatch and the file.
"""

from __future__ import annotations

import datetime
import os
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import torch

from exact.config import ConfigError
from exact.policy.config import INPUT_FIELDS, PolicyConfig
from exact.policy.model.act import ACT, build_act
from exact.policy.normalize import Normalizer

FORMAT = 'exact-act-1'


class CheckpointError(ValueError):
    """A checkpoint file is unreadable, malformed, or does not fit the caller's inputs; names the file."""


@dataclass
class Checkpoint:
    """A loaded checkpoint; ``model`` is on the requested device in eval mode."""

    path: Path
    model: ACT
    config: PolicyConfig
    normalizer: Normalizer
    step: int
    revision: str
    saved_at: str
    optimizer_state: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def source_revision(directory: str | Path | None = None) -> str:
    """``git describe --always --dirty`` of the tree holding ``directory`` (default: this package), else 'unknown'.

    Never raises: a missing git binary, a tree that is not a repository or a slow git all give 'unknown'.
    """
    directory = Path(directory) if directory is not None else Path(__file__).resolve().parent
    try:
        result = subprocess.run(['git', '-C', str(directory), 'describe', '--always', '--dirty'],
                                capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return 'unknown'
    revision = result.stdout.strip()
    return revision if result.returncode == 0 and revision else 'unknown'


def save_checkpoint(path: str | Path, model: ACT, normalizer: Normalizer, step: int = 0,
                    optimizer: torch.optim.Optimizer | None = None, extra: Mapping[str, Any] | None = None,
                    revision: str | None = None) -> Path:
    """Write a checkpoint atomically (temporary file + rename); returns the path.

    ``extra`` must hold plain data (numbers, strings, lists, dicts, tensors) so the file stays weights-only.
    """
    path = Path(path)
    config = model.config
    _check_plain(dict(extra or {}), 'extra')
    if normalizer.state_dim != config.state_input_dim or normalizer.action_dim != config.action_dim:
        raise ValueError(f'save_checkpoint: normalizer dims ({normalizer.state_dim}, {normalizer.action_dim}) do '
                         f'not match the config\'s state input {config.state_input_dim}, action_dim '
                         f'{config.action_dim}')
    payload = {
        'format': FORMAT,
        'config': config.to_dict(),
        'model': {k: v.detach().to('cpu').contiguous() for k, v in model.state_dict().items()},
        'normalizer': normalizer.to_dict(),
        'step': int(step),
        'optimizer': optimizer.state_dict() if optimizer is not None else None,
        'revision': revision if revision is not None else source_revision(),
        'saved_at': datetime.datetime.now(datetime.UTC).isoformat(timespec='seconds'),
        'extra': dict(extra or {}),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f'.{path.name}.tmp{os.getpid()}')
    try:
        torch.save(payload, tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def check_compatible(config: PolicyConfig, expected: PolicyConfig | Mapping[str, Any] | None,
                     where: str | Path) -> None:
    """Raise ``CheckpointError`` naming ``where`` and every field on which ``config`` and ``expected`` differ.

    ``expected`` is a ``PolicyConfig`` (its ``INPUT_FIELDS`` are compared) or a mapping of field names to the
    values the caller needs (only those are compared), e.g. ``{'image_streams': ['camera', 'dig', 'dump']}``.
    """
    if expected is None:
        return
    if isinstance(expected, PolicyConfig):
        wanted = {name: getattr(expected, name) for name in INPUT_FIELDS}
    else:
        known = {f.name for f in fields(PolicyConfig)}
        unknown = sorted(set(expected) - known)
        if unknown:
            raise ValueError(f'expected: unknown PolicyConfig field(s) {unknown}')
        wanted = dict(expected)
    problems = []
    for name, value in wanted.items():
        have = getattr(config, name)
        value = tuple(value) if isinstance(value, list) else value
        if have != value:
            problems.append(f'{name}: checkpoint has {_show(have)}, caller expects {_show(value)}')
    if problems:
        raise CheckpointError(f'{where}: checkpoint does not fit the caller\'s inputs: ' + '; '.join(problems))


def load_checkpoint(path: str | Path, expected: PolicyConfig | Mapping[str, Any] | None = None,
                    device: str | None = None) -> Checkpoint:
    """Load a checkpoint, check it against ``expected`` (see ``check_compatible``) and rebuild the model.

    Args:
        path: Checkpoint file.
        expected: What the caller will feed the policy, or None to skip the check.
        device: Override of ``config.device`` (e.g. 'cpu' for a checkpoint trained on a GPU).
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f'{path}: checkpoint file not found')
    try:
        data = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as exc:  # torch raises many types for corrupt or foreign files
        raise CheckpointError(f'{path}: cannot read checkpoint: {exc}') from exc
    if not isinstance(data, dict) or data.get('format') != FORMAT:
        found = data.get('format') if isinstance(data, dict) else type(data).__name__
        raise CheckpointError(f'{path}: not an ExACT policy checkpoint (format {found!r}, expected {FORMAT!r})')
    missing = sorted({'config', 'model', 'normalizer', 'step'} - set(data))
    if missing:
        raise CheckpointError(f'{path}: checkpoint lacks {missing}')
    try:
        config = PolicyConfig.from_dict(data['config'], where=f'{path}:config')
    except ConfigError as exc:
        raise CheckpointError(str(exc)) from exc
    check_compatible(config, expected, path)
    if device is not None:
        config = config.replace(device=device)
    try:
        normalizer = Normalizer.from_dict(data['normalizer'], where=f'{path}:normalizer')
    except ValueError as exc:
        raise CheckpointError(str(exc)) from exc
    if normalizer.state_dim != config.state_input_dim or normalizer.action_dim != config.action_dim:
        raise CheckpointError(f'{path}: normalizer dims ({normalizer.state_dim}, {normalizer.action_dim}) do not '
                              f'match config ({config.state_input_dim}, {config.action_dim})')
    model = build_act(config, load_backbone_weights=False)
    try:
        model.load_state_dict(data['model'], strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f'{path}: weights do not match the configuration: {exc}') from exc
    model.eval()
    return Checkpoint(path=path, model=model, config=config, normalizer=normalizer, step=int(data['step']),
                      revision=str(data.get('revision', 'unknown')), saved_at=str(data.get('saved_at', '')),
                      optimizer_state=data.get('optimizer'), extra=dict(data.get('extra') or {}))


#: Sub-directories of a run trained with ``exact train --members N`` (one training each, seeds seed .. seed + N - 1).
MEMBER_PREFIX = 'member_'


def run_checkpoints(path: str | Path) -> list[Path]:
    """The checkpoint files a path stands for: a file itself; a run directory its ``checkpoint.pt`` (else
    ``best.pt``); a run of several members (``exact train --members``) every ``member_*/checkpoint.pt``, in
    order (run together as one ``PolicyAverage``); an export directory (``exact export``) its ``member_*.pt``."""
    p = Path(path)
    if p.is_file():
        return [p]
    if not p.is_dir():
        raise CheckpointError(f'{p}: no such checkpoint or run directory')
    for name in ('checkpoint.pt', 'best.pt'):
        if (p / name).is_file():
            return [p / name]
    if (p / 'policy.json').is_file():  # an exact export directory: its members' weights-only checkpoints
        from exact.policy.export import read_manifest

        return [p / m['checkpoint'] for m in read_manifest(p)['members']]
    members = sorted((d for d in p.glob(MEMBER_PREFIX + '*') if d.is_dir()),
                     key=lambda d: (len(d.name), d.name))
    if members:
        return [run_checkpoints(d)[0] for d in members]
    raise CheckpointError(f'{p}: no checkpoint.pt, best.pt or {MEMBER_PREFIX}* run in this directory')


def _check_plain(value: Any, where: str) -> None:
    """Refuse values that ``torch.load(weights_only=True)`` could not read back (numpy arrays, objects)."""
    if value is None or isinstance(value, (bool, int, float, str, torch.Tensor)):
        return
    if isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            _check_plain(item, f'{where}[{i}]')
        return
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, (str, int)):
                raise ValueError(f'save_checkpoint: {where} has a key of type {type(key).__name__}')
            _check_plain(item, f'{where}.{key}')
        return
    raise ValueError(f'save_checkpoint: {where} is a {type(value).__name__}; use plain numbers, strings, lists, '
                     'dicts or tensors (e.g. array.tolist())')


def _show(value: Any) -> str:
    return repr(list(value)) if isinstance(value, tuple) else repr(value)
