"""What the workbench knows about fitting each effect type: start grids, parameters held fixed, coupling.

Any ``exact.hydraulics.Effect`` can be fitted and diagnosed: the workbench only needs a few start values to
try (a coarse grid scanned before the least-squares refinement, so that e.g. a saturation above every
measured speed, where the gradient is zero, is not a dead end) and which parameters to hold fixed because
they cannot be told apart from others. Built-in effects are described here; a user effect describes itself
with optional class attributes (all optional, nothing in the workbench changes)::

    class Stiction(Effect):
        ...
        fit_starts = {'breakaway': (0.0, 0.01, 0.03, 0.1)}   # values to try [param unit]
        fit_fixed = ()                                         # parameters never fitted
        fit_coupled = False                                    # True: acts across joints (fit all together)
        fit_joints = ('boom', 'stick', 'bucket')               # joints it may act on (default: all)

Without ``fit_starts`` the grid is the default value plus, for parameters with finite bounds, points at
20, 50 and 80 % of the range. Discrete and swept parameters (a delay) are always swept over their whole grid
of control steps (a swept one is then refined continuously). An effect reading measured signals
(``inputs = ('oil_temperature',)``) is a candidate only on data that carry them.

Identifiability rules of the built-ins (why some parameters are held fixed):

- asymmetry: ``gain_neg`` = 1; the base gain takes the negative direction's speed, ``gain_pos`` is the ratio
  of the positive to the negative direction (base gain and both direction gains are one degree too many).
- flow_sharing: ``pump_lpm`` stays at its value (430 L/min); only the ratios lpm_per_rad_s / pump_lpm are
  identifiable from speeds, and those are what is reported.
- geometry: ``c2``, ``s2`` = 0; the first-order terms already describe a lever arm over a joint's range and
  the second order is nearly collinear with them there.
- leak: tried on boom, stick and bucket only (the swing is held by its parking brake at neutral). Its drift
  and an offset of the base line differ only where the valve is at neutral, so it is found from the holds at
  neutral in the data (``exact model excite`` has them) and from the free-run error, which integrates it.
- noise: a measurement effect: not a candidate (it does not change the motion); ``fit`` estimates its std
  from the residual (see ``exact.workbench.fitting``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from exact.constants import JOINT_NAMES
from exact.hydraulics import EFFECTS, Effect
from exact.hydraulics.effects.base import default_name

#: A start grid: list of points, each {parameter: (4,) values per joint} (values for joints the effect does
#: not act on are ignored).
Grid = list[dict[str, np.ndarray]]


@dataclass(frozen=True)
class Context:
    """Data facts the start grids scale with.

    Attributes:
        speed: Per joint the 99th percentile of the measured |velocity| (4,) [rad/s].
        has_payload: Whether the data carry a payload.
        signals: The measured signals the data carry.
    """

    speed: np.ndarray
    has_payload: bool = False
    signals: tuple[str, ...] = ('time',)


@dataclass(frozen=True)
class Candidate:
    """How to fit and explain one effect type.

    Attributes:
        cls: The effect class.
        plugin: Import path of a user effect (None for a registered one).
        plugin_file: Resolved file of a 'file.py:Class' plugin.
        starts: Function of the ``Context`` giving the start grid of the continuous parameters.
        fixed: Parameters held at their value (identifiability; see the module docstring).
        coupled: The effect acts across joints: fitted for all joints at once, not joint by joint.
        joints: Joints it may act on.
        needs_payload: Only diagnosable with a payload measure.
        options: Options used when the workbench adds it as a candidate.
    """

    cls: type[Effect]
    plugin: str | None = None
    plugin_file: Path | None = None
    starts: Callable[[Context], Grid] | None = None
    fixed: tuple[str, ...] = ()
    coupled: bool = False
    joints: tuple[str, ...] = JOINT_NAMES
    needs_payload: bool = False
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        """Effect name (prefix of its parameters)."""
        return default_name(self.cls)

    @property
    def term(self) -> str:
        """How the candidate is written in a model spec."""
        return self.plugin if self.plugin is not None else self.cls.type_name

    @property
    def label(self) -> str:
        """Readable name ('dead zone')."""
        return self.name.replace('_', ' ')

    @property
    def inputs(self) -> tuple[str, ...]:
        """Measured signals the effect reads (``Effect.inputs``; payload when ``needs_payload``)."""
        extra = ('payload',) if self.needs_payload and 'payload' not in self.cls.inputs else ()
        return tuple(self.cls.inputs) + extra

    @property
    def continuous(self) -> list[str]:
        """Per-joint and global parameters started from the grid (not fixed, not discrete, not swept)."""
        return [p.name for p in self.cls.params if not (p.discrete or p.sweep) and p.name not in self.fixed]

    @property
    def discrete(self) -> list[str]:
        """Discrete and swept parameters (swept over their grid of control steps; a swept one then refined)."""
        return [p.name for p in self.cls.params if (p.discrete or p.sweep) and p.name not in self.fixed]

    def grid(self, ctx: Context) -> Grid:
        """Start points for the continuous parameters (always including the parameters' defaults)."""
        if self.starts is not None:
            return self.starts(ctx)
        return generic_grid(self.cls)


def _const(name: str, values: Sequence[float]) -> Callable[[Context], Grid]:
    return lambda ctx: [{name: np.full(4, float(v))} for v in values]


def _saturation(ctx: Context) -> Grid:
    return [{'max_speed': np.clip(f * np.maximum(ctx.speed, 1e-3), 1e-3, 20.0)}
            for f in (3.0, 1.05, 0.95, 0.85, 0.7, 0.5)]


def _flow(ctx: Context) -> Grid:
    # flow needed by each joint at its measured top speed, as a fraction f of the pump (430 L/min)
    return [{'lpm_per_rad_s': np.clip(f * 430.0 / np.maximum(ctx.speed, 1e-3), 0.0, 1e5)}
            for f in (0.0, 0.5, 0.8)]


def generic_grid(cls: type[Effect]) -> Grid:
    """Start grid of a user effect: ``fit_starts`` if it has one, else default + 20/50/80 % of bounded ranges."""
    starts = getattr(cls, 'fit_starts', None)
    params = [p for p in cls.params if not (p.discrete or p.sweep)]
    defaults = {p.name: 0.0 if p.default is None else float(p.default) for p in params}
    defaults = {k: min(max(v, p.lower), p.upper) for (k, v), p in zip(defaults.items(), params)}
    if starts:
        names = list(starts)
        points = []
        for combo in itertools.product(*(starts[n] for n in names)):
            point = dict(defaults)
            point.update({n: float(v) for n, v in zip(names, combo)})
            points.append(point)
    else:
        points = [dict(defaults)]
        for p in params:
            if math.isfinite(p.lower) and math.isfinite(p.upper):
                for f in (0.2, 0.5, 0.8):
                    point = dict(defaults)
                    point[p.name] = p.lower + f * (p.upper - p.lower)
                    points.append(point)
    return [{k: np.full(4, v) for k, v in pt.items()} for pt in points]


BUILTIN: dict[str, dict[str, Any]] = {
    'delay': {},
    'lag': {'starts': _const('tau_s', (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.8, 1.2))},
    'slew': {'starts': _const('max_rate', (1000.0, 8.0, 4.0, 2.0, 1.0, 0.5, 0.25))},
    'dead_zone': {'starts': _const('width', (0.0, 0.03, 0.06, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5))},
    'saturation': {'starts': _saturation, 'options': {'shape': 'hard'}},
    'asymmetry': {'starts': _const('gain_pos', (1.0,)), 'fixed': ('gain_neg',)},
    'payload': {'starts': lambda ctx: [{'k_pos': np.zeros(4), 'k_neg': np.zeros(4)}], 'needs_payload': True},
    'oil_temperature': {'starts': _const('n', (0.0, 0.3))},
    'geometry': {'starts': lambda ctx: [{'c1': np.zeros(4), 's1': np.zeros(4)}], 'fixed': ('c2', 's2'),
                 'joints': ('boom', 'stick', 'bucket')},
    'flow_sharing': {'starts': _flow, 'fixed': ('pump_lpm',), 'coupled': True},
    'leak': {'starts': _const('drift', (0.0,)), 'joints': ('boom', 'stick', 'bucket')},
}
#: Registered effect types that are not candidates, with the reason.
NOT_CANDIDATES: dict[str, str] = {'noise': 'measurement effect: changes the measured positions, not the motion'}


def candidate_for(cls: type[Effect], plugin: str | None = None, plugin_file: Path | None = None) -> Candidate:
    """The ``Candidate`` of an effect class (built-in table, or the class's own ``fit_*`` attributes)."""
    if plugin is None and cls.type_name in BUILTIN and EFFECTS.get(cls.type_name) is cls:
        return Candidate(cls, **BUILTIN[cls.type_name])
    joints = tuple(getattr(cls, 'fit_joints', JOINT_NAMES))
    bad = [j for j in joints if j not in JOINT_NAMES]
    if bad:
        raise ValueError(f'{cls.__name__}.fit_joints: unknown joints {bad}')
    return Candidate(cls, plugin, plugin_file, None, tuple(getattr(cls, 'fit_fixed', ())),
                     bool(getattr(cls, 'fit_coupled', False)), joints,
                     bool(getattr(cls, 'fit_needs_payload', False)))


def missing_inputs(cand: Candidate, signals: Sequence[str]) -> str | None:
    """Why ``cand`` is not diagnosable on data carrying ``signals`` (None: it is)."""
    missing = [n for n in cand.inputs if n not in signals]
    if not missing:
        return None
    if missing == ['payload']:
        return 'not diagnosable: the bags carry no payload measure (give --payload-topic)'
    return (f'not diagnosable: the bags carry no {", ".join(missing)} signal (give --signal '
            f'{missing[0]}=TOPIC[:FIELD])')


def registered_candidates(signals: bool | Sequence[str] = True) -> tuple[list[Candidate], dict[str, str]]:
    """Every registered effect type that can be fitted from valve commands, joints and the measured
    ``signals`` the data carry (True: any; False: only time), and the skipped ones with the reason."""
    if isinstance(signals, bool):
        signals = [n for e in EFFECTS.values() for n in e.inputs] + ['payload', 'time'] if signals else ['time']
    out, skipped = [], {}
    for name in sorted(EFFECTS):
        cls = EFFECTS[name]
        if name in NOT_CANDIDATES:
            skipped[name] = NOT_CANDIDATES[name]
            continue
        if cls.stage == 'measurement':
            skipped[name] = 'measurement effect: does not change the motion'
            continue
        cand = candidate_for(cls)
        why = missing_inputs(cand, signals)
        if why:
            skipped[name] = why
            continue
        out.append(cand)
    order = {n: i for i, n in enumerate(BUILTIN)}
    out.sort(key=lambda c: (order.get(c.name, len(order)), c.name))
    return out, skipped
