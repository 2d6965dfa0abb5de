"""Model specifications: the short text that names a model structure, e.g. ``linear+delay+dead_zone@boom``.

Grammar (terms joined by ``+``)::

    SPEC   := [START '+'] TERM ('+' TERM)*  |  START
    START  := 'linear'                        the Eq. 1 line (paper coefficients as start values)
            | PLANT | FILE.yaml               a shipped plant ('paper_linear', 'realistic') or a model YAML
    TERM   := EFFECT ['@' JOINTS] ['(' SETTINGS ')']
    EFFECT := a registered type (delay, lag, slew, dead_zone, saturation, asymmetry, payload, oil_temperature,
              geometry, flow_sharing, leak, noise, or a user effect registered with @register_effect)
            | ['plugin:'] module:Class | ['plugin:'] path/file.py:Class     a user effect by import path
    JOINTS := joint[,joint...] | all          default: all joints (flow_sharing: all joints)
    SETTINGS := key=value[,key=value...]      start values: 'width=0.1' (every listed joint),
                                              'boom.width=0.1' (one joint), global parameters by name,
                                              or option fields ('shape=tanh')

Examples: ``linear``, ``linear+delay@boom(delay_s=0.3)``, ``paper_linear+saturation@boom,stick``,
``fit.yaml+my_effects.py:Stiction@boom``. A spec that is exactly a plant or a YAML file is used as it is
(``ModelSpec.fixed``); anything else is fitted to the data.
"""

from __future__ import annotations

import copy
import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exact.config import ConfigError
from exact.constants import JOINT_NAMES
from exact.hydraulics import EFFECTS, Effect, ValveModel, load_plant, paper_base, resolve_plugin
from exact.hydraulics.effects.base import default_name
from exact.hydraulics.io import plant_path

_TERM = re.compile(r'^(?P<name>[^@()]+?)\s*(?:@\s*(?P<joints>[A-Za-z_,\s]+?))?\s*(?:\((?P<settings>[^()]*)\))?$')
_STAGE_ORDER = {'command': 0, 'velocity': 1, 'measurement': 2}
#: Physical order of the built-in effects inside their stage (hydraulics/effects/builtin.py); user effects last.
CHAIN_ORDER = ('delay', 'lag', 'slew', 'dead_zone', 'saturation', 'asymmetry', 'payload', 'oil_temperature',
               'geometry', 'flow_sharing', 'leak', 'noise')


@dataclass
class Term:
    """One parsed effect term.

    Attributes:
        text: The term as written.
        cls: The effect class.
        plugin: The import path ('module:Class' / 'file.py:Class') for a user effect, else None.
        plugin_file: Resolved file of a 'file.py:Class' plugin.
        joints: Joints the effect acts on.
        values: Start values {(param, joint or None): value}.
        options: Option fields given.
    """

    text: str
    cls: type[Effect]
    plugin: str | None
    plugin_file: Path | None
    joints: tuple[str, ...]
    values: dict[tuple[str, str | None], float] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def type_name(self) -> str:
        """The effect's default name (its type, or the class name in snake case)."""
        return default_name(self.cls)


@dataclass
class ModelSpec:
    """A parsed specification.

    Attributes:
        text: The spec as written.
        model: The model with start values (not fitted yet unless ``fixed``).
        given: Names of parameters whose values were given (from a YAML or SETTINGS); others get
            data-driven start values when fitted.
        fixed: True when the spec is exactly a plant or a model YAML: used as it is, not refitted.
    """

    text: str
    model: ValveModel
    given: set[str]
    fixed: bool


def split_terms(text: str) -> list[str]:
    """Split at '+' outside parentheses."""
    terms, depth, cur = [], 0, ''
    for ch in text:
        if ch == '(':
            depth += 1
        elif ch == ')':
            depth -= 1
        if ch == '+' and depth == 0:
            terms.append(cur.strip())
            cur = ''
        else:
            cur += ch
    terms.append(cur.strip())
    if any(not t for t in terms):
        raise ConfigError(f'model spec {text!r}: empty term (two "+" in a row or a "+" at an end)')
    return terms


def _number(text: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f'{where}: {text!r} is not a number') from None


def resolve_effect(name: str, where: str = 'effect') -> tuple[type[Effect], str | None, Path | None]:
    """(class, plugin import path or None, plugin file or None) of a registered type or an import path."""
    name = name.strip()
    if name.startswith('plugin:'):
        name = name[len('plugin:'):]
    if ':' in name:
        cls, file = resolve_plugin(name, where)
        return cls, name, file
    cls = EFFECTS.get(name)
    if cls is None:
        raise ConfigError(f'{where}: unknown effect {name!r}; known: {sorted(EFFECTS)} or a user effect as '
                          f"'module:Class' / 'file.py:Class'")
    return cls, None, None


def parse_term(text: str, where: str = 'model spec') -> Term:
    """One effect term: ``EFFECT[@JOINTS][(SETTINGS)]``."""
    m = _TERM.match(text.strip())
    if m is None:
        raise ConfigError(f'{where}: cannot read term {text!r}; expected EFFECT[@joint,...][(key=value,...)]')
    cls, plugin, file = resolve_effect(m['name'], f'{where}: {text!r}')
    if m['joints']:
        joints = [j.strip() for j in m['joints'].split(',') if j.strip()]
        if joints == ['all']:
            joints = list(JOINT_NAMES)
        bad = [j for j in joints if j not in JOINT_NAMES]
        if bad:
            raise ConfigError(f'{where}: {text!r}: unknown joint(s) {bad}; known: {list(JOINT_NAMES)} or all')
        joints = [j for j in JOINT_NAMES if j in joints]
    else:
        joints = list(JOINT_NAMES)
    specs = {p.name: p for p in cls.params}
    option_fields = {f.name for f in dataclasses.fields(cls.Options)}
    term = Term(text.strip(), cls, plugin, file, tuple(joints))
    for item in (m['settings'] or '').split(','):
        if not item.strip():
            continue
        if '=' not in item:
            raise ConfigError(f'{where}: {text!r}: setting {item.strip()!r} is not key=value')
        key, value = (s.strip() for s in item.split('=', 1))
        joint, _, pname = key.rpartition('.')
        if pname in option_fields and not joint:
            term.options[pname] = value
            continue
        spec = specs.get(pname)
        if spec is None:
            raise ConfigError(f'{where}: {text!r}: {cls.__name__} has no parameter or option {pname!r}; '
                              f'parameters: {sorted(specs)}, options: {sorted(option_fields)}')
        num = _number(value, f'{where}: {text!r}: {key}')
        if spec.per_joint:
            targets = [joint] if joint else joints
            if joint and joint not in joints:
                raise ConfigError(f'{where}: {text!r}: {key}: joint {joint!r} is not one of the term\'s joints '
                                  f'{joints}')
            for j in targets:
                term.values[(pname, j)] = num
        else:
            if joint:
                raise ConfigError(f'{where}: {text!r}: {pname} is a global parameter (no joint prefix)')
            term.values[(pname, None)] = num
    return term


def _start_values(cls: type[Effect], joints: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """Per-joint start values for required parameters (default None): a neutral 0 inside the bounds."""
    out: dict[str, dict[str, float]] = {j: {} for j in joints}
    for p in cls.params:
        if p.per_joint and p.default is None:
            v = min(max(0.0, p.lower), p.upper)
            for j in joints:
                out[j][p.name] = v
    return out


def build_effect(term: Term, existing: Effect | None = None) -> Effect:
    """The effect of ``term``; merged with ``existing`` (same type already in the model) when given."""
    cls = term.cls
    joints = _start_values(cls, term.joints)
    globals_: dict[str, float] = {}
    options: dict[str, Any] = dict(term.options)
    if existing is not None:
        cfg = existing.to_config()
        for j, vals in cfg.get('joints', {}).items():
            joints.setdefault(j, {}).update(vals)
        globals_.update(cfg.get('params', {}))
        options = {**cfg.get('options', {}), **options}
    for (pname, joint), v in term.values.items():
        if joint is None:
            globals_[pname] = v
        else:
            joints[joint][pname] = v
    joints = {j: joints[j] for j in JOINT_NAMES if j in joints}
    where = f'model spec term {term.text!r}'
    opts = None
    if options:
        opts = {}
        fields = {f.name: f for f in dataclasses.fields(cls.Options)}
        for k, v in options.items():
            default = fields[k].default
            if isinstance(v, str) and isinstance(default, bool):
                v = v.lower() in ('1', 'true', 'yes')
            elif isinstance(v, str) and isinstance(default, (int, float)) and not isinstance(default, bool):
                v = type(default)(_number(v, f'{where}: {k}'))
            opts[k] = v
    effect = cls(joints=joints, params=globals_ or None, options=opts, where=where)
    if existing is not None:
        effect.name = existing.name
        effect.plugin, effect.plugin_file = existing.plugin, existing.plugin_file
        effect._refresh()
    if term.plugin is not None:
        effect.plugin, effect.plugin_file = term.plugin, term.plugin_file
    return effect


def _chain_key(e: Effect, index: int) -> tuple[int, int, int]:
    name = type(e).type_name
    rank = CHAIN_ORDER.index(name) if name in CHAIN_ORDER and e.plugin is None else len(CHAIN_ORDER)
    return (_STAGE_ORDER[e.stage], rank, index)


def with_effect(model: ValveModel, term: Term) -> tuple[ValveModel, list[str]]:
    """A copy of ``model`` with the effect of ``term`` added (or, if the model has one of that class, extended
    to the term's joints), placed in physical chain order. Returns the model and the names of the parameters
    whose values the term gave."""
    effects = list(model.effects)
    same = [i for i, e in enumerate(effects) if type(e) is term.cls]
    if same:
        i = same[0]
        effects[i] = build_effect(term, effects[i])
    else:
        effects.append(build_effect(term))
    effects = [copy.deepcopy(e) for e in effects]
    order = sorted(range(len(effects)), key=lambda i: _chain_key(effects[i], i))
    new = ValveModel(copy.deepcopy(model.base), [effects[i] for i in order], dt=model.dt, name=model.name,
                     description=model.description, payload_unit=model.payload_unit)
    effect = effects[same[0]] if same else effects[-1]
    given = []
    for (pname, joint) in term.values:
        given.append(f'{effect.name}.{pname}' if joint is None else f'{effect.name}.{joint}.{pname}')
    return new, given


def _is_model_file(text: str) -> bool:
    p = Path(text)
    if p.suffix in ('.yaml', '.yml'):
        return True
    try:
        plant_path(text)
        return True
    except FileNotFoundError:
        return False


def parse_spec(text: str | ValveModel, dt: float | None = None) -> ModelSpec:
    """Parse a model spec (grammar in the module docstring) into a ``ModelSpec``.

    Args:
        text: The spec, or a ``ValveModel`` (used as it is).
        dt: Control period of a 'linear' start [s] (default 0.1).
    """
    if isinstance(text, ValveModel):
        return ModelSpec(text.name or 'model', text.copy(), set(text.params()), True)
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(f'model spec: expected text like "linear+delay", got {text!r}')
    terms = split_terms(text)
    first = terms[0]
    if first == 'linear':
        base = paper_base()
        model = ValveModel(base, [], dt=dt or 0.1, name='linear')
        given: set[str] = set()
        rest = terms[1:]
    elif _is_model_file(first):
        try:
            model = load_plant(first)
        except FileNotFoundError as exc:
            raise ConfigError(f'model spec {text!r}: {exc}') from exc
        given = set(model.params())
        rest = terms[1:]
    else:
        model = ValveModel(paper_base(), [], dt=dt or 0.1, name='linear')
        given = set()
        rest = terms
    if dt is not None and abs(model.dt - dt) > 1e-12:
        raise ConfigError(f'model spec {text!r}: the model dt = {model.dt} s differs from the data grid dt = {dt} s')
    for t in rest:
        if t == 'linear' or _is_model_file(t):
            raise ConfigError(f'model spec {text!r}: {t!r} can only be the first term')
        term = parse_term(t, f'model spec {text!r}')
        model, g = with_effect(model, term)
        given.update(g)
    model.name = text
    return ModelSpec(text, model, given, fixed=not rest and first != 'linear')
