"""``ValveModel``: valve commands -> joint velocities, as the Eq. 1 base line plus a chain of effects.

Signal chain of one control step (joint arrays always (swing, boom, stick, bucket), shape (..., 4)):

    V [counts] -> d = V - 8190 -> command effects (delay, lag, slew, dead zone) -> base line (Eq. 1)
      -> velocity [rad/s] -> velocity effects (saturation, asymmetry, payload, oil temperature, geometry, flow
      sharing) -> qdot
    signals (payload, time, oil temperature, ...; ``exact.hydraulics.signals``) -> the effects that declare them
    q [rad] -> measurement effects (noise) -> measured q      (ValveModel.measure, separate from the motion)

Three ways to run a model, which agree exactly when fed the same positions:

- ``step(valve, q, payload, signals)``: one control step, stateful (delay lines, spool states); ``reset()``
  restarts.
- ``predict_velocity(valve, q, payload, signals)``: a whole sequence at once with the measured positions (one-step
  prediction), vectorised over time; the causal filters run over the whole sequence from the reset state.
  This is what fitting uses.
- ``simulate(valve, q0, payload)``: free run, explicit Euler q[n+1] = q[n] + dt * qdot[n] from q0.

Every parameter of the base and the effects is a named float ('base.boom.a', 'dead_zone.boom.width',
'flow_sharing.pump_lpm') with bounds; ``get_params``/``set_params``/``param_bounds`` select any subset by
name or glob pattern, so a generic optimiser can fit any combination (see ``exact.hydraulics.fit``).
"""

from __future__ import annotations

import copy
import fnmatch
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from exact.config import ConfigError
from exact.constants import CONTROL_PERIOD_S, JOINT_NAMES, NEUTRAL, VALVE_MAX, VALVE_MIN
from exact.hydraulics.base import LinearBase
from exact.hydraulics.effects.base import Effect, Param
from exact.hydraulics.signals import ALWAYS, Signals, check_name, column

#: Units the payload may be given in (documentation of the payload effect's k; the model only passes it on).
PAYLOAD_UNITS: tuple[str, ...] = ('m3', 'kg')
_STAGE_RANK = {'command': 0, 'velocity': 1, 'measurement': 2}


def _where_bad(ok: np.ndarray) -> tuple[int, ...]:
    return tuple(int(i) for i in np.argwhere(~ok)[0])


class ValveModel:
    """Valve-to-joint-velocity model: a ``LinearBase`` and an ordered list of effects.

    Attributes:
        base: The Eq. 1 line (parameters 'base.<joint>.a', 'base.<joint>.b').
        effects: The effects in application order (command, then velocity, then measurement stage).
        dt: Control period [s]; delays are interpolated between its steps, the lag is discretised with it, ``simulate``
            integrates with it.
        name: Short name of the plant ('realistic').
        description: Free text.
        payload_unit: Unit of the payload passed to the model: 'm3' (soil volume) or 'kg'.
    """

    def __init__(self, base: LinearBase, effects: Sequence[Effect] = (), *, dt: float = CONTROL_PERIOD_S,
                 name: str = '', description: str = '', payload_unit: str = 'm3', where: str = 'model') -> None:
        if not isinstance(base, LinearBase):
            raise ConfigError(f'{where}.base: expected a LinearBase, got {type(base).__name__}')
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not dt > 0:
            raise ConfigError(f'{where}.dt: must be a number > 0 [s], got {dt!r}')
        if payload_unit not in PAYLOAD_UNITS:
            raise ConfigError(f'{where}.payload_unit: {payload_unit!r} is not one of {list(PAYLOAD_UNITS)}')
        effects = list(effects)
        names: dict[str, int] = {}
        prev: Effect | None = None
        for i, e in enumerate(effects):
            w = f'{where}.effects[{i}]'
            if not isinstance(e, Effect) or isinstance(e, LinearBase):
                raise ConfigError(f'{w}: expected an Effect (not the base), got {type(e).__name__}')
            if e.name in names:
                raise ConfigError(f'{w}: effect name {e.name!r} already used by effects[{names[e.name]}]; give one '
                                  f'of them a different name: (parameter names start with it)')
            names[e.name] = i
            if prev is not None and _STAGE_RANK[e.stage] < _STAGE_RANK[prev.stage]:
                raise ConfigError(f'{w} ({e.name}): a {e.stage}-stage effect cannot follow the {prev.stage}-stage '
                                  f'effect {prev.name!r}; list command effects, then velocity effects, then '
                                  f'measurement effects')
            prev = e
        self.base = base
        self.effects: tuple[Effect, ...] = tuple(effects)
        self.dt = float(dt)
        self.name = name
        self.description = description
        self.payload_unit = payload_unit
        for i, e in enumerate((base, *effects)):
            e.bind(self.dt, where if e is base else f'{where}.effects[{i - 1}]')
        self._command = [e for e in effects if e.stage == 'command']
        self._velocity = [e for e in effects if e.stage == 'velocity']
        self._measurement = [e for e in effects if e.stage == 'measurement']
        self.uses_position = any(e.uses_position for e in (base, *self._command, *self._velocity))
        #: Signals the effects read besides payload and time (``Effect.inputs``), sorted.
        self.inputs: tuple[str, ...] = tuple(sorted({n for e in (base, *effects) for n in type(e).inputs
                                                     if n not in ALWAYS}))
        self._keys: list[tuple[str, Effect, str | None, Param]] = [
            (key, e, joint, spec) for e in (base, *effects) for key, joint, spec in e.param_keys()]
        self._index = {k[0]: i for i, k in enumerate(self._keys)}
        self.reset()

    # ------------------------------------------------------------------ running
    def reset(self) -> None:
        """Restart every state: delay lines and spools at neutral, noise generators at their seeds, time at 0."""
        self._steps = 0
        for e in (self.base, *self.effects):
            e.reset()

    def step(self, valve: Any, q: Any = None, payload: float | None = None,
             signals: Mapping[str, Any] | Signals | None = None) -> np.ndarray:
        """One control step.

        Args:
            valve: Valve commands (4,) [counts] in [0, 16380].
            q: Joint positions (4,) [rad] (needed if an effect depends on them, e.g. geometry).
            payload: Payload [payload_unit], >= 0 (None: 0, or ``signals['payload']``).
            signals: Measured signals of this step by name, scalars ({'oil_temperature': 45.0}); ``time``
                defaults to the time since ``reset`` (steps x dt).

        Returns:
            Joint velocities (4,) [rad/s]. Advances the internal state.
        """
        d = self._valve(valve, 1) - NEUTRAL
        q = self._positions(q, (4,))
        sig = self.signals(payload, signals, None)
        self._steps += 1
        x = d
        for e in self._command:
            x = self._masked(e, e.step(x, q, sig), x)
        v = self.base.apply(x, q, sig)
        for e in self._velocity:
            v = self._masked(e, e.step(v, q, sig), v)
        return v

    def predict_velocity(self, valve: Any, q: Any = None, payload: Any = None,
                         signals: Mapping[str, Any] | Signals | None = None) -> np.ndarray:
        """Velocities of a whole sequence from the reset state, using the given (measured) positions.

        Args:
            valve: Valve commands (N, 4) [counts].
            q: Joint positions (N, 4) [rad] at which each command acts (needed if an effect depends on them).
            payload: Payload (N,) or a scalar [payload_unit]; None = 0 (or ``signals['payload']``).
            signals: Measured signals by name, each (N,) or a scalar; ``time`` defaults to n x dt.

        Returns:
            Joint velocities (N, 4) [rad/s]; equal to N calls of ``step`` after ``reset``. The step state is
            not touched.
        """
        d = self._valve(valve, 2) - NEUTRAL
        q = self._positions(q, d.shape)
        sig = self.signals(payload, signals, len(d))
        x = d
        for e in self._command:
            x = self._masked(e, e.batch(x, q, sig), x)
        v = self.base.apply(x, q, sig)
        for e in self._velocity:
            v = self._masked(e, e.batch(v, q, sig), v)
        return v

    def simulate(self, valve: Any, q0: Any, payload: Any = None, dt: float | None = None,
                 vectorised: bool | None = None, signals: Mapping[str, Any] | Signals | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Free-run simulation from the reset state, explicit Euler.

        Args:
            valve: Valve commands (N, 4) [counts].
            q0: Initial joint positions (4,) [rad].
            payload: Payload (N,) or a scalar [payload_unit]; None = 0.
            dt: Integration step [s]; must equal the model's dt (None: use it). Build the model with another
                dt (``with_dt``) to integrate at another rate.
            vectorised: None: run as one batch when no effect depends on the positions, else step by step;
                False forces the step loop (both give the same numbers).
            signals: Measured signals by name, each (N,) or a scalar (see ``predict_velocity``).

        Returns:
            q (N, 4) [rad]: positions at which each command acts (q[0] = q0, q[n+1] = q[n] + dt * qdot[n]; the
            position after the last command is q[-1] + dt * qdot[-1]), and qdot (N, 4) [rad/s].
            ``predict_velocity(valve, q, payload, signals)`` reproduces qdot exactly. Joint limits are not applied.
        """
        if dt is not None and float(dt) != self.dt:
            raise ValueError(f'simulate: dt={dt} differs from the model dt={self.dt} s (delays and lags are '
                             f'discretised with it); use model.with_dt({dt})')
        valve = self._valve(valve, 2)
        q0 = self._positions(q0, (4,), required=True, name='q0')
        n = len(valve)
        sig = self.signals(payload, signals, n)
        if vectorised is None:
            vectorised = not self.uses_position
        if vectorised:
            if self.uses_position:
                raise ValueError('simulate: vectorised=True needs a model whose effects ignore the positions')
            qdot = self.predict_velocity(valve, None, signals=sig)
            q = np.add.accumulate(np.vstack([q0[None], self.dt * qdot[:-1]]), axis=0)[:n]
            return q, qdot
        model = self.copy()
        model.reset()
        q = np.empty((n, 4))
        qdot = np.empty((n, 4))
        qn = q0.copy()
        for i in range(n):
            q[i] = qn
            qdot[i] = model.step(valve[i], qn, signals=sig.row(i))
            qn = qn + self.dt * qdot[i]
        return q, qdot

    def measure(self, q: Any) -> np.ndarray:
        """Measured positions: q (..., 4) [rad] through the measurement effects (sensor noise).

        Stateful: consecutive calls continue the noise sequences; ``reset()`` restarts them.
        """
        q = np.array(q, dtype=float)
        if q.shape[-1:] != (4,):
            raise ValueError(f'measure: q must have shape (..., 4) [rad], got {q.shape}')
        sig = Signals({'payload': np.zeros(q.shape[:-1] + (1,))})
        for e in self._measurement:
            q = self._masked(e, e.apply(q, q, sig), q)
        return q

    @staticmethod
    def _masked(e: Effect, out: np.ndarray, x: np.ndarray) -> np.ndarray:
        return out if e.all_joints else np.where(e.mask, out, x)

    # ------------------------------------------------------------------ input checks
    @staticmethod
    def _valve(valve: Any, ndim: int) -> np.ndarray:
        a = np.asarray(valve, dtype=float)
        if a.ndim != ndim or a.shape[-1] != 4:
            want = '(4,)' if ndim == 1 else '(N, 4)'
            raise ValueError(f'valve: expected shape {want} [counts], got {a.shape}')
        ok = (a >= VALVE_MIN) & (a <= VALVE_MAX)
        if not ok.all():
            idx = _where_bad(ok)
            raise ValueError(f'valve: value {a[idx]} at index {idx} (joint {JOINT_NAMES[idx[-1]]}) is not a finite '
                             f'command in [{VALVE_MIN}, {VALVE_MAX}] counts')
        return a

    def _positions(self, q: Any, shape: tuple[int, ...], required: bool = False, name: str = 'q') -> np.ndarray:
        if q is None:
            if required or self.uses_position:
                users = [e.name for e in (self.base, *self._command, *self._velocity) if e.uses_position]
                raise ValueError(f'{name}: joint positions are required (effects {users} depend on them)')
            return np.zeros(shape)
        a = np.asarray(q, dtype=float)
        if a.shape != shape:
            raise ValueError(f'{name}: expected shape {shape} [rad], got {a.shape}')
        ok = np.isfinite(a)
        if not ok.all():
            raise ValueError(f'{name}: non-finite value at index {_where_bad(ok)}')
        return a

    def signals(self, payload: Any, signals: Mapping[str, Any] | Signals | None, n: int | None) -> Signals:
        """The checked ``Signals`` of one step (``n`` None: each (1,)) or a sequence of n steps (each (n, 1)).

        ``payload`` (or ``signals['payload']``) defaults to 0 and must be >= 0; ``time`` defaults to the time since
        ``reset`` (one step) or n x dt (a sequence); every input of the effects must be given or have a neutral
        default (``Effect.signal_default``). A ``Signals`` built by this method passes unchanged.
        """
        if isinstance(signals, Signals) and payload is None and all(k in signals for k in (*ALWAYS, *self.inputs)):
            return signals
        given = dict(signals or {})
        if payload is not None:
            if 'payload' in given:
                raise ValueError('payload: given both as the payload argument and in signals')
            given['payload'] = payload
        out = {check_name(name, 'signals'): column(v, name, n) for name, v in given.items()}
        pl = out.get('payload')
        if pl is None:
            out['payload'] = np.zeros((1,) if n is None else (n, 1))
        elif not (pl >= 0).all():
            i = int(np.argwhere(~(pl >= 0).reshape(-1))[0][0])
            raise ValueError(f'payload: value {pl.reshape(-1)[i]} at index {i} is not finite and >= 0')
        if 'time' not in out:
            out['time'] = np.array([self._steps * self.dt]) if n is None else (self.dt * np.arange(n))[:, None]
        for name in self.inputs:
            if name not in out:
                out[name] = self._signal_default(name, n)
        return Signals(out)

    def _signal_default(self, name: str, n: int | None) -> np.ndarray:
        users = [e for e in (self.base, *self.effects) if name in type(e).inputs]
        for e in users:
            value = e.signal_default(name)
            if value is not None:
                return np.full((1,) if n is None else (n, 1), float(value))
        raise ValueError(f'signal {name!r}: effects {[e.name for e in users]} need it; give signals='
                         f'{{{name!r}: ...}}')

    # ------------------------------------------------------------------ parameters
    def param_names(self, which: str | Sequence[str] | None = None) -> list[str]:
        """Names of the selected parameters, in model order.

        Args:
            which: None: every continuous parameter (discrete ones are left out; delays are continuous); a name or glob
                pattern ('base.*', 'dead_zone.boom.width', '*.boom.*'), or a list of them (each must match).
        """
        return [self._keys[i][0] for i in self._select(which)]

    def _select(self, which: str | Sequence[str] | None) -> list[int]:
        if which is None:
            return [i for i, k in enumerate(self._keys) if not k[3].discrete]
        patterns = [which] if isinstance(which, str) else list(which)
        chosen: set[int] = set()
        for pat in patterns:
            if pat in self._index:
                chosen.add(self._index[pat])
                continue
            hits = [i for i, k in enumerate(self._keys) if fnmatch.fnmatchcase(k[0], pat)]
            if not hits:
                raise KeyError(f'no parameter matches {pat!r}; parameters: {[k[0] for k in self._keys]}')
            chosen.update(hits)
        return sorted(chosen)

    def get_params(self, which: str | Sequence[str] | None = None) -> np.ndarray:
        """Values of the selected parameters (see ``param_names``)."""
        return np.array([k[1].get(k[3].name, k[2]) for k in (self._keys[i] for i in self._select(which))])

    def set_params(self, values: Any, which: str | Sequence[str] | None = None) -> None:
        """Set parameters in place: ``values`` aligned with ``param_names(which)``, or a mapping {name: value}.

        Bounds and, for discrete parameters, the dt grid are checked. Changing a delay resets its delay line.
        """
        if isinstance(values, Mapping):
            bad = [n for n in values if n not in self._index]
            if bad:
                raise KeyError(f'unknown parameter(s) {bad}; parameters: {[k[0] for k in self._keys]}')
            idx = [self._index[n] for n in values]
            values = list(values.values())
        else:
            idx = self._select(which)
        values = np.asarray(values, dtype=float).reshape(-1)
        if len(values) != len(idx):
            raise ValueError(f'set_params: {len(values)} values for {len(idx)} parameters')
        groups: dict[int, list[tuple[str, str | None, float]]] = {}
        for i, v in zip(idx, values):
            _, e, joint, spec = self._keys[i]
            groups.setdefault(id(e), []).append((spec.name, joint, float(v)))
        by_id = {id(e): e for e in (self.base, *self.effects)}
        for eid, items in groups.items():
            by_id[eid].set_many(items)

    def param_bounds(self, which: str | Sequence[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bound arrays of the selected parameters."""
        specs = [self._keys[i][3] for i in self._select(which)]
        return np.array([s.lower for s in specs]), np.array([s.upper for s in specs])

    def param_spec(self, name: str) -> Param:
        """The ``Param`` declaration behind a parameter name."""
        if name not in self._index:
            raise KeyError(f'unknown parameter {name!r}; parameters: {[k[0] for k in self._keys]}')
        return self._keys[self._index[name]][3]

    def param_grid(self, name: str) -> np.ndarray:
        """Candidate values of a discrete or swept parameter (a delay): every whole number of steps of dt within
        its bounds."""
        spec = self.param_spec(name)
        if not (spec.discrete or spec.sweep):
            raise ValueError(f'{name} is continuous; only discrete and swept parameters have a grid')
        lo = int(np.ceil(spec.lower / self.dt - 1e-9))
        hi = int(np.floor(spec.upper / self.dt + 1e-9))
        return np.arange(lo, hi + 1) * self.dt

    def params(self) -> dict[str, float]:
        """Every parameter (continuous and discrete) by name."""
        return {k[0]: k[1].get(k[3].name, k[2]) for k in self._keys}

    def effect(self, name: str) -> Effect:
        """The effect called ``name`` ('base' for the base line)."""
        for e in (self.base, *self.effects):
            if e.name == name:
                return e
        raise KeyError(f'no effect {name!r}; effects: {[e.name for e in self.effects]}')

    # ------------------------------------------------------------------ copies and YAML form
    def copy(self) -> ValveModel:
        """Independent deep copy (parameters and state)."""
        return copy.deepcopy(self)

    def with_dt(self, dt: float) -> ValveModel:
        """A copy discretised with another control period [s]."""
        return ValveModel(copy.deepcopy(self.base), copy.deepcopy(list(self.effects)), dt=dt, name=self.name,
                          description=self.description, payload_unit=self.payload_unit)

    def to_dict(self) -> dict[str, Any]:
        """YAML-safe mapping of the whole model (the file format of ``save_model``)."""
        out: dict[str, Any] = {}
        if self.name:
            out['name'] = self.name
        if self.description:
            out['description'] = self.description
        out['dt'] = self.dt
        out['payload_unit'] = self.payload_unit
        out['base'] = self.base.to_config()
        out['effects'] = [e.to_config() for e in self.effects]
        return out

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ValveModel) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def describe(self) -> str:
        """Readable summary: unit, dt, and every effect with its joints and parameters."""
        lines = [f'ValveModel {self.name or "(unnamed)"}: dt={self.dt} s, base unit {self.base.options.unit}, '
                 f'payload in {self.payload_unit}']
        for e in (self.base, *self.effects):
            vals = ', '.join(f'{k[len(e.name) + 1:]}={e.get(s.name, j):.6g}' for k, j, s in e.param_keys())
            lines.append(f'  {e.name} [{e.stage if e is not self.base else "base"}]: {vals}')
        return '\n'.join(lines)

    def __repr__(self) -> str:
        return f'ValveModel(name={self.name!r}, dt={self.dt}, effects={[e.name for e in self.effects]})'
