"""A randomised family of plants: one base plant YAML and the ranges its parameters are drawn from, per machine.

Robust training (``exact generate --plant-family FAMILY``) records every demonstration on a machine of its own,
drawn from the family, so a policy learns from valves that start later or sooner, dead zones wider or narrower,
quicker or slower machines and pumps of several sizes, instead of the one plant (``realistic``) every other
demonstration used. A family file (``params/plants/families/*.yaml``)::

    name: realistic_family
    base: realistic                 # a plant name or YAML (relative: next to this file)
    draws:                          # applied in order to the base plant's YAML
      - {name: delay, effect: delay, param: delay_s, op: add, range: [-0.1, 0.15]}
      - {name: dead_zone, effect: dead_zone, param: width, op: add, range: [-0.05, 0.07], per: joint}
      - {name: speed, effect: base, param: [a, b], op: scale, range: [0.7, 1.1]}
      - {effect: saturation, param: max_speed, op: scale, like: speed}

``effect`` is an effect ``type`` of the base plant (or ``base``, the Eq. 1 line); ``param`` one or several of
its per-joint parameters (``joints``; an ``all`` entry is expanded to the four joints first) or of its
``params``; ``op`` is ``add``, ``scale`` or ``set``; ``per`` is ``machine`` (one value for every joint, the
default) or ``joint`` (a value each); ``like`` reuses a named draw instead of drawing (top speed and the flow
limit scale together); ``min`` clips the result (default 0: no negative delay or width).

A draw is reproducible from its seed: :meth:`PlantFamily.sample` gives the drawn values (``{name: value or
[per joint]}``), :meth:`PlantFamily.plant_dict` the plant YAML they make, which ``exact generate`` writes next to
each episode's bag (``plants/episode_000.yaml``) so every demonstration's machine can be read back and rerun.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exact.config import ConfigError, read_yaml, write_yaml
from exact.constants import JOINT_NAMES
from exact.hydraulics.io import model_from_dict, plant_path, plants_dir

OPS = ('add', 'scale', 'set')
PERS = ('machine', 'joint')


@dataclass(frozen=True)
class Draw:
    """One randomised parameter of the family (see the module docstring)."""

    name: str
    effect: str
    params: tuple[str, ...]
    op: str
    low: float
    high: float
    per: str = 'machine'
    like: str | None = None
    min: float | None = 0.0

    def value(self, rng: np.random.Generator, drawn: Mapping[str, Any]) -> float | list[float]:
        if self.like is not None:
            return drawn[self.like]
        if self.per == 'joint':
            return [float(v) for v in rng.uniform(self.low, self.high, len(JOINT_NAMES))]
        return float(rng.uniform(self.low, self.high))


def _draw_from(entry: Any, where: str, names: Mapping[str, Draw]) -> Draw:
    if not isinstance(entry, Mapping):
        raise ConfigError(f'{where}: expected a mapping, got {entry!r}')
    unknown = sorted(set(entry) - {'name', 'effect', 'param', 'op', 'range', 'per', 'like', 'min'})
    if unknown:
        raise ConfigError(f'{where}: unknown keys {unknown}')
    for key in ('effect', 'param', 'op'):
        if key not in entry:
            raise ConfigError(f'{where}: missing {key!r}')
    op, per, like = entry['op'], entry.get('per', 'machine'), entry.get('like')
    if op not in OPS:
        raise ConfigError(f'{where}.op: {op!r} is not one of {list(OPS)}')
    if per not in PERS:
        raise ConfigError(f'{where}.per: {per!r} is not one of {list(PERS)}')
    if like is not None:
        if like not in names:
            raise ConfigError(f'{where}.like: no earlier draw named {like!r} (known: {sorted(names)})')
        low = high = float('nan')
        per = names[like].per  # a reused draw is per joint or per machine as the draw it reuses
    else:
        rng = entry.get('range')
        if not (isinstance(rng, list | tuple) and len(rng) == 2 and all(isinstance(v, int | float) for v in rng)
                and np.isfinite(rng).all() and rng[0] <= rng[1]):
            raise ConfigError(f'{where}.range: expected [low, high] with low <= high, got {rng!r}')
        low, high = float(rng[0]), float(rng[1])
    params = entry['param'] if isinstance(entry['param'], list) else [entry['param']]
    name = str(entry.get('name') or f"{entry['effect']}.{'+'.join(map(str, params))}")
    if name in names:
        raise ConfigError(f'{where}.name: {name!r} is drawn twice')
    minimum = entry.get('min', 0.0)
    return Draw(name, str(entry['effect']), tuple(map(str, params)), op, low, high, per, like,
                None if minimum is None else float(minimum))


def _apply(value: float, op: str, x: float) -> float:
    return x if op == 'set' else value + x if op == 'add' else value * x


class PlantFamily:
    """A base plant and its draws; :meth:`sample` and :meth:`plant_dict` make one machine of the family."""

    def __init__(self, name: str, base: dict, draws: list[Draw], where: str = 'family') -> None:
        self.name, self.base, self.draws, self.where = name, base, draws, where
        for d in draws:  # every draw must land somewhere: checked once, on the base
            places = self._targets(copy.deepcopy(base), d)
            if d.per == 'joint' and any(j is None for *_, j in places):
                raise ConfigError(f'{where}: draw {d.name!r} is per joint but {d.params} is machine-wide')
        model_from_dict(self.plant_dict(self.sample(np.random.default_rng(0))), f'{where} (a drawn plant)')

    @classmethod
    def load(cls, spec: str | Path) -> PlantFamily:
        """A family by file path or by name (``params/plants/families/NAME.yaml``)."""
        path = Path(spec)
        if not (path.suffix in ('.yaml', '.yml') and path.is_file()):
            folder = plants_dir() / 'families'
            path = folder / f'{spec}.yaml'
            if not path.is_file():
                known = sorted(f.stem for f in folder.glob('*.yaml')) if folder.is_dir() else []
                raise FileNotFoundError(f'no plant family {spec!r} (a YAML file, or a name in {folder}: {known})')
        data = read_yaml(path)
        where = str(path)
        if not isinstance(data, Mapping) or 'base' not in data or not isinstance(data.get('draws'), list):
            raise ConfigError(f'{where}: a plant family needs base: PLANT and draws: [...]')
        base_spec = str(data['base'])
        local = path.parent / base_spec
        base_file = local if local.suffix in ('.yaml', '.yml') and local.is_file() else plant_path(base_spec)
        draws: list[Draw] = []
        for i, entry in enumerate(data['draws']):
            draws.append(_draw_from(entry, f'{where}: draws[{i}]', {d.name: d for d in draws}))
        return cls(str(data.get('name', path.stem)), read_yaml(base_file), draws, where)

    def sample(self, rng: np.random.Generator) -> dict[str, float | list[float]]:
        drawn: dict[str, Any] = {}
        for d in self.draws:
            drawn[d.name] = d.value(rng, drawn)
        return drawn

    def _targets(self, data: dict, d: Draw) -> list[tuple[dict, str, int | None]]:
        """The (mapping, key, joint index) places of ``d`` in the plant dict ``data`` (joint None: machine-wide)."""
        if d.effect == 'base':
            entries = [data['base']]
        else:
            entries = [e for e in data.get('effects', []) if isinstance(e, Mapping) and e.get('type') == d.effect]
        if not entries:
            raise ConfigError(f'{self.where}: draw {d.name!r}: the base plant has no {d.effect!r} effect')
        places = []
        for e in entries:
            joints = e.setdefault('joints', {})
            common = joints.pop('all', {})
            for name in JOINT_NAMES:
                joints[name] = {**common, **joints.get(name, {})}
            for p in d.params:
                if p in (e.get('params') or {}):
                    places.append((e['params'], p, None))
                    continue
                for j, name in enumerate(JOINT_NAMES):
                    if p not in joints[name]:
                        raise ConfigError(f'{self.where}: draw {d.name!r}: {d.effect} has no {p!r} for {name}')
                    places.append((joints[name], p, j))
        return places

    def plant_dict(self, drawn: Mapping[str, Any]) -> dict:
        """The base plant's YAML with the drawn values applied (a new dict; the family is unchanged)."""
        data = copy.deepcopy(self.base)
        for d in self.draws:
            x = drawn[d.name]
            for mapping, key, j in self._targets(data, d):
                v = _apply(float(mapping[key]), d.op, float(x[j] if isinstance(x, list) else x))
                mapping[key] = v if d.min is None or d.op == 'scale' else max(d.min, v)  # scale keeps signs
        data['name'] = f"{self.name}_draw"
        data['description'] = f'a machine drawn from the plant family {self.name}: ' + ', '.join(
            f'{k} {_text(v)}' for k, v in drawn.items())
        return data

    def write(self, drawn: Mapping[str, Any], path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_yaml(path, self.plant_dict(drawn))
        return path


def _text(v: Any) -> str:
    return '/'.join(f'{x:.3g}' for x in v) if isinstance(v, list) else f'{v:.3g}'
