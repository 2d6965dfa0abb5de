"""Measured signals a valve model's effects may use: payload, time, oil temperature, pressures, engine speed.

An effect declares the signals it reads by name (``inputs = ('oil_temperature',)``) and receives them in
``apply(x, q, s)`` / ``step`` / ``batch`` as the third argument, a ``Signals``: ``s.oil_temperature`` is an array
of shape (..., 1) aligned with x (one step: (1,); a sequence: (N, 1)), in the signal's unit. Names are Python
identifiers; the project's conventions:

| name | unit | source |
|---|---|---|
| ``payload`` | m^3 or kg (``ValveModel.payload_unit``) | soil in the bucket; always present (0 when not given) |
| ``time`` | s | time since the start of the recording (the model: since ``reset``); always present |
| ``oil_temperature`` | degC | hydraulic oil (``/excavator/oil_temperature``, sensor_msgs/Temperature) |
| any other | the topic's unit | ``exact model ... --signal NAME=TOPIC:FIELD`` (pump pressures [Pa], engine speed) |

``ValveModel.step`` / ``predict_velocity`` / ``simulate`` take ``signals={'oil_temperature': ...}`` (scalars or
(N,) arrays); a signal an effect needs and nobody gives is the effect's neutral value if it has one
(``Effect.signal_default``: the oil-temperature effect's reference temperature), else an error naming the effect
and the signal.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

#: Signals every model has: payload (0 when not given) and time (since reset when not given).
ALWAYS: tuple[str, ...] = ('payload', 'time')
#: Names a signal cannot have (the residual analysis' own variables).
RESERVED: tuple[str, ...] = ('command', 'direction', 'others', 'xcorr', 'acorr')


def check_name(name: Any, where: str = 'signal') -> str:
    """``name`` if it is a valid signal name (an identifier, not reserved), else ValueError naming ``where``."""
    if not isinstance(name, str) or not name.isidentifier() or name in RESERVED:
        raise ValueError(f'{where}: {name!r} is not a valid signal name (a Python identifier, not one of '
                         f'{list(RESERVED)})')
    return name


class Signals(Mapping):
    """Read-only signals by name, each an array (..., 1); attribute access ``s.oil_temperature``."""

    __slots__ = ('_values',)

    def __init__(self, values: Mapping[str, np.ndarray]) -> None:
        object.__setattr__(self, '_values', dict(values))

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith('__') or name == '_values':
            raise AttributeError(name)
        try:
            return self._values[name]
        except KeyError:
            raise AttributeError(f'no signal {name!r}; signals: {sorted(self._values)} (declare it in the '
                                 f"effect's inputs)") from None

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError('Signals are read-only')

    def __getitem__(self, name: str) -> np.ndarray:
        return self._values[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def row(self, i: int) -> Signals:
        """The signals of step ``i`` of a sequence, each (1,) (what ``ValveModel.step`` passes on)."""
        return Signals({k: v[i] for k, v in self._values.items()})

    def slice(self, a: int, b: int) -> Signals:
        """Steps a..b-1 of a sequence."""
        return Signals({k: v[a:b] for k, v in self._values.items()})

    def __repr__(self) -> str:
        return f'Signals({sorted(self._values)})'


def column(value: Any, name: str, n: int | None) -> np.ndarray:
    """One signal as (n, 1) (a sequence) or (1,) (one step, ``n`` None) float array; finite values only."""
    a = np.asarray(value, dtype=float)
    if n is None:
        if a.size != 1:
            raise ValueError(f'signal {name}: expected a scalar for one step, got shape {a.shape}')
        a = a.reshape(1)
    elif a.ndim == 0:
        a = np.full((n, 1), float(a))
    elif a.shape == (n,):
        a = a[:, None]
    elif a.shape != (n, 1):
        raise ValueError(f'signal {name}: expected shape ({n},) or a scalar, got {a.shape}')
    ok = np.isfinite(a)
    if not ok.all():
        i = int(np.argwhere(~ok.reshape(-1))[0][0])
        raise ValueError(f'signal {name}: non-finite value {a.reshape(-1)[i]} at index {i}')
    return a
