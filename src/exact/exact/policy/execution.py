"""How a policy's action chunks become one action per control step: ACT's temporal ensembling, open-loop chunks,
execution horizons; numpy only. The one runtime of the ``act_policy`` node and of ``exact eval``.

Part 1, ``TemporalEnsembler`` (the checkpoint's own execution, ``temporal_ensemble_mode`` and ``_m``).

Mode 'ensemble': the policy is queried every step; each new chunk A_s (chunk_size, dim) predicts steps
s .. s + chunk_size - 1. The action executed at step t is

    a_t = sum_i w_i A_i[t] / sum_i w_i,   w_i = exp(-m * i),

over all chunks that predicted step t, with i = 0 the OLDEST of them (so with m > 0 older predictions weigh
more, as in ACT; m = 0 is a plain average; m < 0 weighs the newest more, and m = -1 all but replans every step
from the newest chunk: each older prediction counts e^-1 of the next newer one).
The running weighted sums are kept per future step together with a
COUNT of predictions, so a genuine zero action counts like any other value (the original ACT marks empty
slots by "action == 0" and silently drops zero actions).

Mode 'off': no ensembling; each chunk runs open loop for chunk_size steps, then a new one is needed.

One interface runs both modes::

    ens.reset()
    for each step:
        chunk = policy(obs) if ens.needs_query() else None
        action = ens.update(chunk)

``needs_query()`` is always True in 'ensemble' mode; in 'off' mode it is True when no chunk is running. Passing
a chunk in 'off' mode always (re)starts open-loop execution from that chunk's first step; passing None when a
chunk is needed raises.

Part 2, executions (``Execution``, ``parse_execution``, ``HorizonEnsembler``).

An *execution* turns the chunks a policy predicts into one action per control step. It has the interface of
``TemporalEnsembler`` below (``chunk_size``, ``reset()``, ``needs_query()``, ``update(chunk)``),
so ``PolicyRunner(model, normalizer, ensembler=...)`` runs any of them from the same checkpoint. Specs (the
``--execution`` option of ``exact eval``)::

    config              the checkpoint's own settings (temporal_ensemble_mode and _m)
    ensemble[:m=M]      ACT: query every step, average all overlapping chunks, w_i = exp(-M i), i = 0 oldest
    off                 query every chunk_size steps, run each chunk open loop (ACT with ensembling off)
    horizon:h=H[,m=M]   query every H steps, ensemble the overlapping chunks of those queries (weights as above)

``horizon`` spans the two ACT modes: H = 1 is ACT's ensembling, H = chunk_size is 'off'. In between, each action
averages only ceil(chunk_size / H) predictions instead of chunk_size. This is the one change ``exact eval``
proposes against the smooth valve commands of plain ACT (``--baselines`` evaluates H = chunk_size / 3, i.e. 10 for
chunk 30): averaging ~30 chunks predicted from different observations cancels whatever fast content the chunks
hold (their fast components are not in phase from one query to the next), while a short horizon keeps each
chunk's own fast detail and still blends the chunk boundaries, which open-loop chunks ('off') turn into jumps.

Evidence on synthetic chunks (docs/policy-results.md has the trained policies: there the horizon change did not
lower the error, L2 training and newest-weighted ensembling did): chunks that hold recorded valve
commands (4 reach and dig_dump episodes, 4 seeds each) with +-1..3 steps of timing jitter and smooth per-chunk
errors (offset + drift of 0-800 counts). ACT's ensembling gives a > 1 Hz spectral error of 0.44-0.90; H = 10
lowers it to 0.31-0.56 (lower in 94-100 % of the cases), H = 5 to 0.33-0.76 (100 %), 'off' reaches 0.27-1.30
(worse than ACT in up to 69 % of the cases once the chunks disagree: boundary jumps). The phase-sensitive
tracking error goes the other way (a mean-square criterion prefers the average), and re-planning only every H
steps slows the reaction to what the policy sees: ``exact eval`` reports success, both errors and L1 per row.

``M`` may be negative (the newest prediction weighs more; ``ensemble:m=-1`` equals ``horizon:h=1,m=-1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exact.constants import ENSEMBLE_MODES

#: Execution kinds a spec may name.
KINDS: tuple[str, ...] = ('config', 'ensemble', 'off', 'horizon')


class TemporalEnsembler:
    """Online temporal ensembler; see the module docstring.

    Args:
        chunk_size: Steps per predicted chunk (K).
        m: Decay of the weights w_i = exp(-m * i); any sign (ACT: 0.01), |m| * (chunk_size - 1) <= 700.
        mode: 'ensemble' or 'off'.
    """

    def __init__(self, chunk_size: int, m: float = 0.01, mode: str = 'ensemble') -> None:
        if chunk_size < 1:
            raise ValueError(f'chunk_size: must be >= 1, got {chunk_size}')
        if not np.isfinite(m) or abs(m) * (chunk_size - 1) > 700:
            raise ValueError(f'm: must be finite with |m| * (chunk_size - 1) <= 700 (the weights exp(-m * i) must '
                             f'stay finite), got {m} for chunk_size {chunk_size}')
        if mode not in ENSEMBLE_MODES:
            raise ValueError(f'mode: {mode!r} is not one of {list(ENSEMBLE_MODES)}')
        self.chunk_size = int(chunk_size)
        self.m = float(m)
        self.mode = mode
        #: weights by index i = 0 (oldest) .. chunk_size - 1 (newest possible)
        self.weights = np.exp(-self.m * np.arange(self.chunk_size))
        self.reset()

    def reset(self) -> None:
        """Forget all predictions (start of an episode)."""
        self.step = 0  # steps emitted since reset
        self._dim: int | None = None
        self._sum: np.ndarray | None = None  # (K, dim) weighted sums for steps t .. t+K-1
        self._wsum = np.zeros(self.chunk_size)  # (K,) sums of weights
        self._count = np.zeros(self.chunk_size, dtype=np.int64)  # (K,) predictions per future step
        self._chunk: np.ndarray | None = None  # 'off' mode: chunk being executed
        self._offset = 0  # 'off' mode: next index into _chunk

    def needs_query(self) -> bool:
        """True if the next ``update`` must get a new chunk."""
        if self.mode == 'ensemble':
            return True
        return self._chunk is None or self._offset >= self.chunk_size

    def update(self, chunk: np.ndarray | None) -> np.ndarray:
        """Add the chunk predicted at this step (or None between queries in 'off' mode) -> action (dim,)."""
        if chunk is None:
            if self.needs_query():
                raise ValueError(f'update: a new chunk is needed at step {self.step} (mode {self.mode!r})')
        else:
            chunk = self._check(chunk)
        if self.mode == 'off':
            if chunk is not None:
                self._chunk, self._offset = chunk, 0
            action = self._chunk[self._offset].copy()
            self._offset += 1
        else:
            # index i of this prediction for future step t + j is the number already held for it (< K - j)
            w = self.weights[self._count]  # (K,)
            self._sum += w[:, None] * chunk
            self._wsum += w
            self._count += 1
            action, self._sum, self._wsum, self._count = advance_window(self._sum, self._wsum, self._count)
        self.step += 1
        return action

    def _check(self, chunk: np.ndarray) -> np.ndarray:
        chunk = np.array(chunk, dtype=np.float64)  # a copy: the caller may reuse its buffer
        if chunk.ndim != 2 or chunk.shape[0] != self.chunk_size:
            raise ValueError(f'update: expected a chunk of shape ({self.chunk_size}, dim), got {chunk.shape}')
        if self._dim is None:
            self._dim = chunk.shape[1]
            self._sum = np.zeros((self.chunk_size, self._dim))
        elif chunk.shape[1] != self._dim:
            raise ValueError(f'update: action dim changed from {self._dim} to {chunk.shape[1]}')
        if not np.all(np.isfinite(chunk)):
            raise ValueError(f'update: non-finite values in the chunk at step {self.step}')
        return chunk


def advance_window(total: np.ndarray, wsum: np.ndarray, count: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The weighted mean for the current step, and the window shifted by one step (the new last step empty).

    ``total`` (K, dim) holds the weighted sum of the predictions for steps t .. t+K-1, ``wsum`` (K,) their weights
    and ``count`` (K,) how many predictions each step holds.
    """
    action = total[0] / wsum[0]
    total = np.roll(total, -1, axis=0)
    total[-1] = 0.0
    wsum = np.roll(wsum, -1)
    wsum[-1] = 0.0
    count = np.roll(count, -1)
    count[-1] = 0
    return action, total, wsum, count



class HorizonEnsembler:
    """Query every ``horizon`` steps and ensemble the chunks of those queries (count-based, like ACT's).

    Args:
        chunk_size: Steps per predicted chunk (K).
        horizon: Steps between queries, 1 .. K (1: ACT's temporal ensembling, K: open-loop chunks).
        m: Decay of the weights w_i = exp(-m * i), i = 0 the oldest prediction of a step; any finite value
            (m < 0 weighs the newest more).
    """

    def __init__(self, chunk_size: int, horizon: int, m: float = 0.01) -> None:
        if chunk_size < 1:
            raise ValueError(f'chunk_size: must be >= 1, got {chunk_size}')
        if not 1 <= horizon <= chunk_size:
            raise ValueError(f'horizon: must be in 1 .. chunk_size ({chunk_size}), got {horizon}')
        if not math.isfinite(m):
            raise ValueError(f'm: must be finite, got {m}')
        self.chunk_size = int(chunk_size)
        self.horizon = int(horizon)
        self.m = float(m)
        self.weights = np.exp(-self.m * np.arange(self.chunk_size))  # (K,) by index i (0 = oldest)
        self.reset()

    def reset(self) -> None:
        """Forget all predictions (start of an episode)."""
        self.step = 0
        self._sum: np.ndarray | None = None  # (K, dim) weighted sums for steps t .. t+K-1
        self._wsum = np.zeros(self.chunk_size)
        self._count = np.zeros(self.chunk_size, dtype=np.int64)

    def needs_query(self) -> bool:
        """True every ``horizon`` steps, starting with the first."""
        return self.step % self.horizon == 0

    def update(self, chunk: np.ndarray | None) -> np.ndarray:
        """Add the chunk predicted at this step (None between queries) -> action (dim,)."""
        if self.needs_query():
            if chunk is None:
                raise ValueError(f'update: a new chunk is needed at step {self.step} (horizon {self.horizon})')
            chunk = np.array(chunk, dtype=np.float64)
            if chunk.ndim != 2 or chunk.shape[0] != self.chunk_size:
                raise ValueError(f'update: expected a chunk of shape ({self.chunk_size}, dim), got {chunk.shape}')
            if not np.all(np.isfinite(chunk)):
                raise ValueError(f'update: non-finite values in the chunk at step {self.step}')
            if self._sum is None:
                self._sum = np.zeros_like(chunk)
            elif chunk.shape[1] != self._sum.shape[1]:
                raise ValueError(f'update: action dim changed from {self._sum.shape[1]} to {chunk.shape[1]}')
            w = self.weights[self._count]  # (K,)
            self._sum += w[:, None] * chunk
            self._wsum += w
            self._count += 1
        elif chunk is not None:
            raise ValueError(f'update: no chunk expected at step {self.step} (the next query is due at step '
                             f'{self.step + self.horizon - self.step % self.horizon})')
        action, self._sum, self._wsum, self._count = advance_window(self._sum, self._wsum, self._count)
        self.step += 1
        return action


@dataclass(frozen=True)
class Execution:
    """A parsed execution spec (see the module docstring).

    Attributes:
        kind: One of ``KINDS``.
        m: Ensemble decay, or None for the checkpoint's ``temporal_ensemble_m``.
        horizon: Steps between queries ('horizon' only).
    """

    kind: str
    m: float | None = None
    horizon: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f'execution: unknown kind {self.kind!r}; known: {list(KINDS)}')
        if self.kind == 'horizon' and (self.horizon is None or self.horizon < 1):
            raise ValueError(f'execution horizon: needs h >= 1, got {self.horizon}')
        if self.kind != 'horizon' and self.horizon is not None:
            raise ValueError(f'execution {self.kind}: h is only valid for horizon')
        if self.kind in ('config', 'off') and self.m is not None:
            raise ValueError(f'execution {self.kind}: m is not valid here')
        if self.m is not None and not math.isfinite(self.m):
            raise ValueError(f'execution {self.kind}: m must be finite, got {self.m}')

    @property
    def spec(self) -> str:
        """The canonical spec string (parses back to this execution)."""
        keys = []
        if self.horizon is not None:
            keys.append(f'h={self.horizon}')
        if self.m is not None:
            keys.append(f'm={self.m:g}')
        return self.kind + (':' + ','.join(keys) if keys else '')

    @property
    def slug(self) -> str:
        """File- and key-friendly name, e.g. 'horizon_h10'."""
        return self.spec.replace(':', '_').replace(',', '_').replace('=', '').replace('-', 'neg').replace('.', 'p')

    def build(self, chunk_size: int, config_m: float, config_mode: str) -> TemporalEnsembler | HorizonEnsembler:
        """The ensembler for a policy of ``chunk_size`` whose config says ``config_m`` and ``config_mode``."""
        m = config_m if self.m is None else self.m
        if self.kind == 'config':
            return TemporalEnsembler(chunk_size, config_m, config_mode)
        if self.kind == 'ensemble':
            return TemporalEnsembler(chunk_size, m, 'ensemble')
        if self.kind == 'off':
            return TemporalEnsembler(chunk_size, config_m, 'off')
        if self.horizon > chunk_size:
            raise ValueError(f'execution {self.spec}: horizon {self.horizon} exceeds the policy\'s chunk_size '
                             f'{chunk_size}')
        return HorizonEnsembler(chunk_size, self.horizon, m)

    def describe(self, chunk_size: int, config_m: float, config_mode: str) -> str:
        """One line for tables, e.g. 'query every step, ensemble m=0.01'."""
        m = config_m if self.m is None else self.m
        kind, horizon = self.kind, self.horizon
        if kind == 'config':
            kind = config_mode
        if kind == 'ensemble' or (kind == 'horizon' and horizon == 1):
            return f'query every step, ensemble {chunk_size} chunks, m={m:g}'
        if kind == 'off' or (kind == 'horizon' and horizon >= chunk_size):
            return f'query every {chunk_size} steps, chunks open loop'
        return f'query every {horizon} steps, ensemble {math.ceil(chunk_size / horizon)} chunks, m={m:g}'


def parse_execution(spec: str) -> Execution:
    """'horizon:h=10,m=0.01' -> Execution; errors name the spec and what is wrong."""
    text = spec.strip()
    kind, _, rest = text.partition(':')
    kind = kind.strip()
    values: dict[str, float] = {}
    if rest.strip():
        for item in rest.split(','):
            key, eq, value = item.partition('=')
            key = key.strip()
            if not eq or key not in ('h', 'm'):
                raise ValueError(f'execution {spec!r}: expected KIND[:h=H,m=M], got item {item!r}')
            if key in values:
                raise ValueError(f'execution {spec!r}: {key} given twice')
            try:
                values[key] = float(value)
            except ValueError as exc:
                raise ValueError(f'execution {spec!r}: {key}={value!r} is not a number') from exc
    horizon = values.get('h')
    if horizon is not None and horizon != int(horizon):
        raise ValueError(f'execution {spec!r}: h must be a whole number of steps, got {horizon:g}')
    try:
        return Execution(kind, values.get('m'), None if horizon is None else int(horizon))
    except ValueError as exc:
        raise ValueError(f'execution {spec!r}: {exc}') from exc


__all__ = ['ENSEMBLE_MODES', 'KINDS', 'Execution', 'HorizonEnsembler', 'TemporalEnsembler', 'advance_window',
           'parse_execution']
