"""The building block of a valve model: an ``Effect`` with named, bounded parameters, and its registry.

An effect is one physical phenomenon (a delay, a dead zone, flow sharing, ...) acting on one stage of the
signal chain of ``ValveModel``:

- ``'command'``: the valve command as deviation from neutral ``d = V - NEUTRAL`` [counts] (zero = neutral,
  +-``FULL`` = full deflection). Delay, spool lag, slew limit and dead zone live here.
- ``'velocity'``: the joint velocity [rad/s] after the base line (Eq. 1). Asymmetry, payload, geometry,
  saturation and flow sharing live here.
- ``'measurement'``: the measured joint position [rad] (``ValveModel.measure``); sensor noise lives here.

Parameters are floats declared once per class as ``Param`` (name, default, bounds, unit); most are per joint
(a value for each joint the effect acts on), some are global (one value, e.g. the pump capacity). An effect
acts on the joints listed for it and the model leaves the other joints untouched, so an effect never needs
to handle "not configured" joints itself. Settings that are not fitted (a shape choice, a seed) are the
effect's ``Options``: a frozen dataclass loaded with ``exact.config.from_dict``.

An effect computes with numpy on arrays of shape (..., 4) in joint order (swing, boom, stick, bucket):
``apply(x, q, s)`` is the stateless form, used for both a single step (x (4,)) and a whole sequence
(x (N, 4)); ``s`` holds the measured signals (``exact.hydraulics.signals.Signals``: ``s.payload``, ``s.time`` and
those named in the effect's ``inputs``, each (..., 1)). Stateful effects (delay, lag) override ``batch`` (whole
sequence from the reset state), ``step`` (one step, advancing the internal state) and ``reset``; both forms must
give the same numbers.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from exact.config import ConfigError, from_dict, to_dict
from exact.constants import JOINT_NAMES, N_JOINTS, NEUTRAL
from exact.hydraulics.signals import Signals

#: Full valve deflection from neutral [counts]; the command stage works on d = V - NEUTRAL in [-FULL, FULL].
FULL: float = float(NEUTRAL)
#: Stages of the signal chain, in the order a model applies them ('base' is the Eq. 1 line).
STAGES: tuple[str, ...] = ('command', 'base', 'velocity', 'measurement')


@dataclass(frozen=True)
class Param:
    """One fit parameter of an effect.

    Attributes:
        name: Key in YAML and in parameter names ('width' -> 'dead_zone.boom.width'); a Python identifier.
        default: Value used when a listed joint (or the effect, for a global parameter) omits it; None makes
            the parameter required.
        lower: Smallest allowed value (inclusive); -inf for none.
        upper: Largest allowed value (inclusive); inf for none.
        unit: Unit for documentation and messages ('s', 'rad/s', '-', ...).
        doc: One-line meaning.
        per_joint: True: one value per joint the effect acts on; False: one value for the effect.
        discrete: True: the value must be a whole number of control steps (a multiple of the model's dt);
            such parameters are swept on ``ValveModel.param_grid`` rather than fitted continuously.
        sweep: True (a continuous parameter whose error has a local minimum near every control step, like a
            delay): fits first sweep it over the whole steps of ``ValveModel.param_grid``, then refine it.
    """

    name: str
    default: float | None
    lower: float = -math.inf
    upper: float = math.inf
    unit: str = '-'
    doc: str = ''
    per_joint: bool = True
    discrete: bool = False
    sweep: bool = False

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f'Param name {self.name!r} is not an identifier')
        if not self.lower <= self.upper:
            raise ValueError(f'Param {self.name}: lower {self.lower} > upper {self.upper}')
        if self.default is not None and not self.lower <= self.default <= self.upper:
            raise ValueError(f'Param {self.name}: default {self.default} outside [{self.lower}, {self.upper}]')

    def check(self, value: Any, where: str) -> float:
        """``value`` as float, or ConfigError naming ``where`` if it is not a number inside the bounds."""
        if isinstance(value, str):
            hint = ''
            try:
                float(value)
                hint = ' (PyYAML reads a number with an exponent but no decimal point, like 1e-6, as text: ' \
                       'write 1.0e-6)'
            except ValueError:
                pass
            raise ConfigError(f'{where}: expected a number [{self.unit}], got the string {value!r}{hint}')
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ConfigError(f'{where}: expected a number [{self.unit}], got {value!r}')
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f'{where}: expected a finite number [{self.unit}], got {value}')
        if not self.lower <= value <= self.upper:
            raise ConfigError(f'{where}: {value} outside the bounds [{self.lower}, {self.upper}] [{self.unit}]')
        return value


@dataclass(frozen=True)
class NoOptions:
    """An effect without options."""


class Effect:
    """Base class of every effect (built-in and user plugins); see the module docstring.

    Class attributes a subclass sets:
        type_name: Registered YAML name ('dead_zone'); a plugin loaded by import path may leave it empty
            (its YAML names it by ``plugin:``). It is also the default effect name (prefix of the parameter
            names); without it the default is the class name in snake case (Stiction -> 'stiction').
        stage: 'command', 'velocity' or 'measurement'.
        params: The ``Param`` declarations.
        Options: Frozen dataclass of non-fitted settings (default: none).
        uses_position: Whether the output depends on the joint positions q. Default True (safe); effects that
            ignore q set False, which lets ``ValveModel.simulate`` run as one vectorised batch.
        inputs: Names of the measured signals it reads besides ``payload`` and ``time`` (always there), e.g.
            ``('oil_temperature',)``; the model requires them (or their ``signal_default``) and the workbench
            diagnoses the effect only on data that carry them.

    Inside ``apply``/``step``/``batch``: ``self.p.<name>`` is a per-joint parameter as an array (4,) (values
    of joints the effect does not act on are defaults and their output is discarded) or a global parameter
    as a float; ``self.options`` the options; ``self.dt`` the control period [s]; ``self.mask`` (4,) bool.
    """

    type_name: ClassVar[str] = ''
    stage: ClassVar[str] = 'velocity'
    params: ClassVar[tuple[Param, ...]] = ()
    Options: ClassVar[type] = NoOptions
    uses_position: ClassVar[bool] = True
    inputs: ClassVar[tuple[str, ...]] = ()

    def __init__(self, joints: Mapping[str, Mapping[str, Any] | None] | Iterable[str] | str | None = None,
                 params: Mapping[str, Any] | None = None, options: Any = None, name: str | None = None,
                 where: str = '') -> None:
        """Build an effect.

        Args:
            joints: The joints it acts on, each with its per-joint parameter values: a mapping
                {joint: {param: value}} (a joint key 'all' gives values for every joint, specific joints
                override it), or a list of joint names / 'all' (every per-joint parameter at its default).
            params: Values of the global parameters (missing ones take their defaults).
            options: ``Options`` instance or mapping.
            name: Unique name of this effect inside a model (prefix of its parameter names); default
                ``type_name``.
            where: Location for error messages (file and key).
        """
        cls = type(self)
        where = where or cls.__name__
        if cls.stage not in ('command', 'velocity', 'measurement'):
            raise ConfigError(f'{where}: effect class {cls.__name__} has invalid stage {cls.stage!r}')
        if isinstance(cls.inputs, str) or not all(isinstance(n, str) and n.isidentifier() for n in cls.inputs):
            raise ConfigError(f'{where}: effect class {cls.__name__}: inputs must be a tuple of signal names, got '
                              f'{cls.inputs!r}')
        self.name: str = name if name is not None else default_name(cls)
        reserved = self.name == 'base' and cls.type_name != 'base'
        if not isinstance(self.name, str) or not self.name.isidentifier() or reserved:
            raise ConfigError(f'{where}.name: {self.name!r} is not a valid effect name (an identifier, not "base")')
        self.dt: float = 0.1
        self.plugin: str | None = None  # set by the YAML loader for effects named by import path
        self.plugin_file: Any = None  # resolved Path of a plugin given as 'file.py:Class'
        self.options = self._build_options(options, where)
        self._specs: dict[str, Param] = {p.name: p for p in cls.params}
        self._joint_params = tuple(p for p in cls.params if p.per_joint)
        self._global_params = tuple(p for p in cls.params if not p.per_joint)
        self._build_globals(params, where)
        self._build_joints(joints, where)
        self._refresh()
        self.reset()

    # ---------------------------------------------------------------- construction
    def _build_options(self, options: Any, where: str) -> Any:
        cls = type(self)
        if options is None:
            return cls.Options()
        if isinstance(options, cls.Options):
            return options
        if not isinstance(options, Mapping):
            raise ConfigError(f'{where}.options: expected a mapping, got {options!r}')
        return from_dict(cls.Options, dict(options), f'{where}.options')

    def _build_globals(self, params: Mapping[str, Any] | None, where: str) -> None:
        params = {} if params is None else params
        if not isinstance(params, Mapping):
            raise ConfigError(f'{where}.params: expected a mapping, got {params!r}')
        known = [p.name for p in self._global_params]
        unknown = sorted(set(params) - set(known))
        if unknown:
            hint = ' (per-joint parameters go under joints:)' if set(unknown) & set(self._specs) else ''
            raise ConfigError(f'{where}.params: unknown parameter(s) {unknown}{hint}; known: {known}')
        self._globals: dict[str, float] = {}
        for p in self._global_params:
            if p.name in params:
                self._globals[p.name] = p.check(params[p.name], f'{where}.params.{p.name}')
            elif p.default is None:
                raise ConfigError(f'{where}.params: missing required parameter {p.name!r} [{p.unit}]')
            else:
                self._globals[p.name] = float(p.default)

    def _build_joints(self, joints: Any, where: str) -> None:
        if joints is None:
            raise ConfigError(f'{where}.joints: missing: list the joints the effect acts on ({list(JOINT_NAMES)})')
        if isinstance(joints, str):
            joints = [joints]
        if not isinstance(joints, Mapping):
            if not isinstance(joints, Iterable):
                raise ConfigError(f'{where}.joints: expected a mapping or a list of joint names, got {joints!r}')
            joints = {j: None for j in joints}
        unknown = sorted(set(joints) - set(JOINT_NAMES) - {'all'})
        if unknown:
            raise ConfigError(f'{where}.joints: unknown joint(s) {unknown}; known: {list(JOINT_NAMES)} or "all"')
        if not joints:
            raise ConfigError(f'{where}.joints: empty: list the joints the effect acts on')
        common = joints.get('all') or {}
        active = list(JOINT_NAMES) if 'all' in joints else [j for j in JOINT_NAMES if j in joints]
        self.mask = np.array([j in active for j in JOINT_NAMES])
        self.all_joints = bool(self.mask.all())
        known = [p.name for p in self._joint_params]
        self._values: dict[str, np.ndarray] = {
            p.name: np.full(N_JOINTS, 0.0 if p.default is None else float(p.default)) for p in self._joint_params}
        for key in ['all'] + list(JOINT_NAMES):
            if key not in joints:
                continue
            given = joints[key] or {}
            if not isinstance(given, Mapping):
                raise ConfigError(f'{where}.joints.{key}: expected a mapping of parameters, got {given!r}')
            unknown = sorted(set(given) - set(known))
            if unknown:
                hint = ' (global parameters go under params:)' if set(unknown) & set(self._specs) else ''
                raise ConfigError(f'{where}.joints.{key}: unknown parameter(s) {unknown}{hint}; known: {known}')
        for j, joint in enumerate(JOINT_NAMES):
            if joint not in active:
                continue
            given = {**common, **(joints.get(joint) or {})}
            for p in self._joint_params:
                key = joint if p.name in (joints.get(joint) or {}) else 'all'
                if p.name in given:
                    self._values[p.name][j] = p.check(given[p.name], f'{where}.joints.{key}.{p.name}')
                elif p.default is None:
                    raise ConfigError(f'{where}.joints.{joint}: missing required parameter {p.name!r} [{p.unit}]')

    # ---------------------------------------------------------------- parameters
    @property
    def joints(self) -> tuple[str, ...]:
        """Names of the joints this effect acts on, in joint order."""
        return tuple(j for j, m in zip(JOINT_NAMES, self.mask) if m)

    def param_keys(self) -> list[tuple[str, str | None, Param]]:
        """(full name, joint or None, Param) of every parameter, globals first, then per joint."""
        keys: list[tuple[str, str | None, Param]] = [(f'{self.name}.{p.name}', None, p) for p in self._global_params]
        for joint in self.joints:
            keys += [(f'{self.name}.{joint}.{p.name}', joint, p) for p in self._joint_params]
        return keys

    def get(self, param: str, joint: str | None = None) -> float:
        """Value of ``param`` (of ``joint`` for a per-joint parameter)."""
        spec = self._spec(param, joint)
        if spec.per_joint:
            return float(self._values[param][JOINT_NAMES.index(joint)])
        return self._globals[param]

    def set(self, param: str, value: float, joint: str | None = None) -> None:
        """Set ``param`` (of ``joint`` for a per-joint parameter); checks the bounds and the dt grid."""
        self.set_many([(param, joint, value)])

    def set_many(self, items: Iterable[tuple[str, str | None, float]]) -> None:
        """Set several (param, joint, value) at once (one refresh)."""
        for param, joint, value in items:
            spec = self._spec(param, joint)
            where = f'{self.name}.{joint}.{param}' if spec.per_joint else f'{self.name}.{param}'
            value = spec.check(value, where)
            if spec.discrete:
                self._check_grid(spec, value, where)
            if spec.per_joint:
                self._values[param][JOINT_NAMES.index(joint)] = value
            else:
                self._globals[param] = value
        self._refresh()

    def _spec(self, param: str, joint: str | None) -> Param:
        spec = self._specs.get(param)
        if spec is None:
            raise KeyError(f'effect {self.name!r} has no parameter {param!r}; known: {list(self._specs)}')
        if spec.per_joint and joint not in self.joints:
            raise KeyError(f'effect {self.name!r} parameter {param!r} is per joint; joint {joint!r} is not one of '
                           f'its joints {list(self.joints)}')
        if not spec.per_joint and joint is not None:
            raise KeyError(f'effect {self.name!r} parameter {param!r} is global; got joint {joint!r}')
        return spec

    def _check_grid(self, spec: Param, value: float, where: str) -> None:
        steps = value / self.dt
        if abs(steps - round(steps)) > 1e-6:
            raise ConfigError(f'{where}: {value} [{spec.unit}] is not a whole number of control steps of '
                              f'dt = {self.dt} s')

    def bind(self, dt: float, where: str = '') -> None:
        """Set the control period [s] (called by the model); checks discrete parameters against it."""
        self.dt = float(dt)
        for key, joint, spec in self.param_keys():
            if spec.discrete:
                self._check_grid(spec, self.get(spec.name, joint), f'{where or self.name}: {key}')
        self._refresh()

    def steps(self, param: str) -> np.ndarray:
        """A discrete per-joint parameter as whole control steps, int array (4,)."""
        return np.rint(self._values[param] / self.dt).astype(int)

    def _refresh(self) -> None:
        self.p = types.SimpleNamespace(**{k: v.copy() for k, v in self._values.items()}, **self._globals)
        self.prepare()

    # ---------------------------------------------------------------- hooks for subclasses
    def prepare(self) -> None:
        """Recompute derived quantities after a parameter or dt change (override if needed)."""

    def apply(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        """Stateless effect on x (..., 4); q (..., 4) [rad]; s the signals, each (..., 1) (``s.payload``, ...)."""
        raise NotImplementedError(f'{type(self).__name__} must implement apply() (or batch() and step())')

    def batch(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        """Effect on a whole sequence x (N, 4), starting from the reset state; does not touch step state."""
        return self.apply(x, q, s)

    def step(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        """Effect on one step x (4,), advancing the internal state."""
        return self.apply(x, q, s)

    def signal_default(self, name: str) -> float | None:
        """Value of input signal ``name`` at which the effect is neutral, used when no one gives the signal
        (None: the signal is required). Override for an effect with a natural reference (a temperature)."""
        return None

    def reset(self) -> None:
        """Return to the initial state (valves at neutral for a long time)."""

    # ---------------------------------------------------------------- YAML form
    def to_config(self) -> dict[str, Any]:
        """YAML-safe mapping that rebuilds this effect (``ValveModel``'s 'effects' list entry)."""
        cls = type(self)
        out: dict[str, Any] = {}
        if self.plugin is not None:
            out['plugin'] = self.plugin
        else:
            out['type'] = cls.type_name
        if self.name != default_name(cls):
            out['name'] = self.name
        if dataclasses.fields(cls.Options):
            out['options'] = to_dict(self.options)
        if self._global_params:
            out['params'] = {p.name: self._globals[p.name] for p in self._global_params}
        out['joints'] = {joint: {p.name: float(self._values[p.name][JOINT_NAMES.index(joint)])
                                 for p in self._joint_params} for joint in self.joints}
        return out

    def __repr__(self) -> str:
        return f'{type(self).__name__}(name={self.name!r}, joints={list(self.joints)})'


def default_name(cls: type[Effect]) -> str:
    """Default name of an effect of class ``cls``: its ``type_name``, else the class name in snake case."""
    if cls.type_name:
        return cls.type_name
    return re.sub(r'(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])', '_', cls.__name__).lower()


#: Registered effect classes by YAML name.
EFFECTS: dict[str, type[Effect]] = {}


def register_effect(cls: type[Effect]) -> type[Effect]:
    """Class decorator: make ``cls`` available in YAML as ``type: <cls.type_name>``."""
    if not (isinstance(cls, type) and issubclass(cls, Effect)):
        raise TypeError(f'register_effect: {cls!r} is not an Effect subclass')
    if not cls.type_name or not cls.type_name.isidentifier():
        raise ValueError(f'register_effect: {cls.__name__}.type_name {cls.type_name!r} is not an identifier')
    old = EFFECTS.get(cls.type_name)
    if old is not None and (old.__module__, old.__qualname__) != (cls.__module__, cls.__qualname__):
        raise ValueError(f'register_effect: {cls.type_name!r} is already registered by '
                         f'{old.__module__}.{old.__qualname__}')
    EFFECTS[cls.type_name] = cls
    return cls
