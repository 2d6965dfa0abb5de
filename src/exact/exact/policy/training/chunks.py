"""Training targets: the action chunk of every step of an episode, with its padding mask (numpy only)."""

from __future__ import annotations

import numpy as np


def make_chunks(actions: np.ndarray, chunk_size: int, pad_value: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Chunks of an episode: actions (T, A) -> chunks (T, K, A), is_pad (T, K).

    Chunk t holds actions t .. t + K - 1; steps past the episode end are filled with ``pad_value`` and marked
    True in ``is_pad`` (the model masks them in the CVAE encoder and the loss, so their value never matters).
    """
    actions = np.asarray(actions)
    if actions.ndim != 2 or actions.shape[0] == 0:
        raise ValueError(f'actions: expected a non-empty (T, A) array, got shape {actions.shape}')
    if chunk_size < 1:
        raise ValueError(f'chunk_size: must be >= 1, got {chunk_size}')
    steps = actions.shape[0]
    index = np.arange(steps)[:, None] + np.arange(chunk_size)[None, :]  # (T, K)
    is_pad = index >= steps
    chunks = actions[np.minimum(index, steps - 1)]  # (T, K, A)
    chunks[is_pad] = pad_value
    return chunks, is_pad
