"""One configuration style for the core: YAML files mapped onto frozen dataclasses.

Every configurable part of the core describes itself as a frozen dataclass (fields documented, checks
in ``__post_init__``). ``load_dataclass`` fills one from a YAML mapping and names the file and key of
anything wrong, so a typo in a parameter file is an error rather than a silently ignored setting.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar('T')


class ConfigError(ValueError):
    """A configuration file or mapping is wrong; the message names the file and the key."""


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``; errors name the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read: {exc.strerror or exc}') from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: not valid YAML: {exc}') from exc
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping at the top level, got {type(data).__name__}')
    return data


def write_yaml(path: str | Path, data: dict[str, Any]) -> None:
    """Write ``data`` as block-style YAML, keys in insertion order."""
    Path(path).write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None))


def _convert(value: Any, hint: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError('; '.join(errors))
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ConfigError(f'{where}: expected a mapping for {hint.__name__}, got {value!r}')
        return from_dict(hint, value, where)
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f'{where}: expected a list, got {value!r}')
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f'{where}[{i}]') for i, v in enumerate(value))
        if origin is tuple and args:
            if len(args) != len(value):
                raise ConfigError(f'{where}: expected {len(args)} values, got {len(value)}')
            return tuple(_convert(v, a, f'{where}[{i}]') for i, (v, a) in enumerate(zip(value, args)))
        item = args[0] if args else Any
        conv = [_convert(v, item, f'{where}[{i}]') for i, v in enumerate(value)]
        return tuple(conv) if origin is tuple else conv
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f'{where}: expected a mapping, got {value!r}')
        kt, vt = args if args else (Any, Any)
        return {_convert(k, kt, where): _convert(v, vt, f'{where}.{k}') for k, v in value.items()}
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f'{where}: expected a number, got {value!r}')
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{where}: expected an integer, got {value!r}')
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{where}: expected true or false, got {value!r}')
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f'{where}: expected a string, got {value!r}')
        return value
    return value


def from_dict(cls: type[T], data: dict[str, Any], where: str = '') -> T:
    """Build dataclass ``cls`` from ``data``; unknown keys, wrong types and failed checks name ``where``."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f'{where or cls.__name__}: unknown key(s) {unknown}; known: {sorted(fields)}')
    kwargs = {}
    for name, value in data.items():
        key = f'{where}.{name}' if where else name
        kwargs[name] = _convert(value, hints[name], key)
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f'{where or cls.__name__}: {exc}') from exc
    except ValueError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f'{where or cls.__name__}: {exc}') from exc


def load_dataclass(cls: type[T], path: str | Path, section: str | None = None) -> T:
    """Load dataclass ``cls`` from YAML file ``path`` (optionally from one top-level ``section``)."""
    data = read_yaml(path)
    where = str(path)
    if section is not None:
        if section not in data:
            raise ConfigError(f'{path}: missing section {section!r}')
        data = data[section]
        where = f'{path}:{section}'
    return from_dict(cls, data, where)


def to_dict(obj: Any) -> Any:
    """Plain-Python (YAML-safe) form of a dataclass tree."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj
