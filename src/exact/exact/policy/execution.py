"""Temporal ensembling of action chunks (ACT), online and count-based; numpy only.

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
"""

from __future__ import annotations

import numpy as np

MODES: tuple[str, ...] = ('ensemble', 'off')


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
        if mode not in MODES:
            raise ValueError(f'mode: {mode!r} is not one of {list(MODES)}')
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

