"""YAML form of a valve model: ``load_model``, ``save_model``, plugin resolution and the shipped plants.

File format (every key documented; unknown keys are errors that name the file and the key)::

    name: realistic                 # optional short name
    description: ...                # optional free text
    dt: 0.1                         # control period [s]
    payload_unit: m3                # 'm3' or 'kg' (unit of the payload passed to the model)
    base:                           # the Eq. 1 line (exact.hydraulics.base)
      unit: rad_per_step            # 'rad_per_step' (default) or 'rad_per_s'
      step_s: 0.1                   # step the rad_per_step unit refers to [s]
      neutral_hold: true            # exactly neutral -> exactly zero velocity
      joints:                       # every joint: gain a [unit/count], offset b [unit]
        swing: {a: -2.8227e-6, b: 2.3118e-2}
        ...
    effects:                        # applied in this order: command, then velocity, then measurement effects
      - type: dead_zone             # a registered effect (exact.hydraulics.EFFECTS) ...
        joints:                     # the joints it acts on, each with its per-joint parameters
          boom: {width: 0.15}       # ('all: {...}' sets every joint; specific joints override it)
      - plugin: my_effects:Stiction # ... or a user effect by import path, or 'file.py:Class' relative to the YAML
        name: stiction              # optional unique name (default: the type); prefixes the parameter names
        options: {}                 # non-fitted settings of the effect, if it has any
        params: {}                  # global (not per-joint) parameters, if it has any
        joints: {boom: {breakaway: 0.02}}

``save_model`` writes every parameter explicitly; ``load_model(save_model(m))`` equals ``m`` exactly.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from exact.config import ConfigError, read_yaml, write_yaml
from exact.constants import CONTROL_PERIOD_S
from exact.hydraulics.base import LinearBase
from exact.hydraulics.effects.base import EFFECTS, Effect
from exact.hydraulics.model import ValveModel
from exact.resources import params_dir

_TOP_KEYS = ('name', 'description', 'dt', 'payload_unit', 'base', 'effects')
_BASE_KEYS = ('unit', 'step_s', 'neutral_hold', 'joints')
_EFFECT_KEYS = ('type', 'plugin', 'name', 'options', 'params', 'joints')
_FILE_MODULES: dict[str, Any] = {}
#: The plant a simulator uses unless told otherwise (``load_plant()``, ``SimConfig``, the sim_excavator node).
DEFAULT_PLANT = 'realistic'


def resolve_plugin(spec: str, where: str = 'plugin',
                   base_dir: str | Path | None = None) -> tuple[type[Effect], Path | None]:
    """The Effect class named by ``spec``: 'package.module:Class' (imported) or 'path/file.py:Class'.

    A relative file path is taken relative to ``base_dir`` (the YAML file's folder; default: the working
    directory). Returns the class and the resolved file (None for an import path).
    """
    if not isinstance(spec, str) or ':' not in spec:
        raise ConfigError(f"{where}: expected 'module:Class' or 'file.py:Class', got {spec!r}")
    mod_name, _, cls_name = spec.rpartition(':')
    file: Path | None = None
    if mod_name.endswith('.py'):
        file = Path(mod_name)
        if not file.is_absolute():
            file = Path(base_dir or '.') / file
        file = file.resolve()
        if not file.is_file():
            raise ConfigError(f'{where}: plugin file {str(file)!r} does not exist')
        module = _load_file(file, where)
    else:
        try:
            module = importlib.import_module(mod_name)
        except ImportError as exc:
            raise ConfigError(f'{where}: cannot import module {mod_name!r}: {exc}') from exc
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise ConfigError(f'{where}: module {mod_name!r} has no attribute {cls_name!r}')
    if not (isinstance(cls, type) and issubclass(cls, Effect)) or issubclass(cls, LinearBase):
        raise ConfigError(f'{where}: {spec!r} is not an Effect subclass (exact.hydraulics.Effect)')
    return cls, file


def _load_file(file: Path, where: str) -> Any:
    key = str(file)
    if key in _FILE_MODULES:
        return _FILE_MODULES[key]
    name = f'exact_user_effect_{file.stem}_{hashlib.sha1(key.encode()).hexdigest()[:8]}'
    spec = importlib.util.spec_from_file_location(name, file)
    if spec is None or spec.loader is None:
        raise ConfigError(f'{where}: cannot load {key!r} as a Python module')
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses in the plugin look their module up here
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[name]
        raise ConfigError(f'{where}: importing {key!r} failed: {type(exc).__name__}: {exc}') from exc
    _FILE_MODULES[key] = module
    return module


def _check_keys(data: Any, known: tuple[str, ...], where: str) -> None:
    if not isinstance(data, Mapping):
        raise ConfigError(f'{where}: expected a mapping, got {data!r}')
    unknown = sorted(set(data) - set(known), key=str)
    if unknown:
        raise ConfigError(f'{where}: unknown key(s) {unknown}; known: {list(known)}')


def effect_from_dict(entry: Any, where: str = 'effect', base_dir: str | Path | None = None) -> Effect:
    """One effect from its YAML mapping (an entry of the 'effects' list)."""
    _check_keys(entry, _EFFECT_KEYS, where)
    if ('type' in entry) == ('plugin' in entry):
        raise ConfigError(f"{where}: give exactly one of 'type' (a registered effect: {sorted(EFFECTS)}) or "
                          f"'plugin' (module:Class)")
    file = None
    if 'type' in entry:
        cls = EFFECTS.get(entry['type'])
        if cls is None:
            raise ConfigError(f"{where}.type: unknown effect {entry['type']!r}; known: {sorted(EFFECTS)} (or name a "
                              f"user effect with 'plugin: module:Class')")
    else:
        cls, file = resolve_plugin(entry['plugin'], f'{where}.plugin', base_dir)
    effect = cls(joints=entry.get('joints'), params=entry.get('params'), options=entry.get('options'),
                 name=entry.get('name'), where=where)
    if 'plugin' in entry:
        effect.plugin = entry['plugin']
        effect.plugin_file = file
    return effect


def model_from_dict(data: Mapping[str, Any], where: str = 'model', base_dir: str | Path | None = None) -> ValveModel:
    """A ``ValveModel`` from its YAML mapping; errors name ``where`` (the file) and the key."""
    _check_keys(data, _TOP_KEYS, where)
    if 'base' not in data:
        raise ConfigError(f'{where}: missing key base (the Eq. 1 line)')
    base = data['base']
    _check_keys(base, _BASE_KEYS, f'{where}.base')
    options = {k: base[k] for k in ('unit', 'step_s', 'neutral_hold') if k in base}
    base_model = LinearBase(joints=base.get('joints'), options=options, where=f'{where}.base')
    effects = data.get('effects') or []
    if not isinstance(effects, list):
        raise ConfigError(f'{where}.effects: expected a list, got {effects!r}')
    built = [effect_from_dict(e, f'{where}.effects[{i}]', base_dir) for i, e in enumerate(effects)]
    for key in ('name', 'description', 'payload_unit'):
        if key in data and not isinstance(data[key], str):
            raise ConfigError(f'{where}.{key}: expected a string, got {data[key]!r}')
    dt = data.get('dt', CONTROL_PERIOD_S)
    return ValveModel(base_model, built, dt=dt, name=data.get('name', ''), description=data.get('description', ''),
                      payload_unit=data.get('payload_unit', 'm3'), where=where)


def load_model(path: str | Path) -> ValveModel:
    """Load a valve model from a YAML file (format: module docstring)."""
    path = Path(path)
    return model_from_dict(read_yaml(path), str(path), base_dir=path.parent)


def save_model(model: ValveModel, path: str | Path) -> None:
    """Write ``model`` as YAML (every parameter explicit); plugin files are referenced relative to ``path``."""
    path = Path(path)
    data = model.to_dict()
    for entry, effect in zip(data['effects'], model.effects):
        file = getattr(effect, 'plugin_file', None)
        if file is not None:
            cls_name = entry['plugin'].rpartition(':')[2]
            try:
                rel = os.path.relpath(file, path.resolve().parent)
            except ValueError:  # another drive
                rel = str(file)
            entry['plugin'] = f'{Path(rel).as_posix()}:{cls_name}'
            effect.plugin = entry['plugin']
    write_yaml(path, data)


def plants_dir() -> Path:
    """The folder of the shipped plants: ``plants/`` of the params folder (:func:`exact.resources.params_dir`)."""
    folder = params_dir() / 'plants'
    if not folder.is_dir():
        raise FileNotFoundError(f'no plants folder {folder}')
    return folder


def plant_path(name: str) -> Path:
    """Path of a shipped plant ('paper_linear', 'realistic') or of a YAML file given by path."""
    p = Path(name)
    if p.suffix in ('.yaml', '.yml') and p.is_file():
        return p
    folder = plants_dir()
    p = folder / f'{name}.yaml'
    if not p.is_file():
        known = sorted(f.stem for f in folder.glob('*.yaml'))
        raise FileNotFoundError(f'no plant {name!r} in {folder}; known: {known}')
    return p


def load_plant(name: str = DEFAULT_PLANT) -> ValveModel:
    """Load a shipped plant by name (default: the realistic plant) or a model YAML by path."""
    return load_model(plant_path(name))
