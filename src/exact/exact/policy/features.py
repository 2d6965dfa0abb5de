"""The state vector a policy takes, from the measured joints: the joints, plus the bucket tip with ``tip_input``.

One function, used by the training data (``exact.policy.training.dataset``) and at inference
(``exact.policy.inference``), so both see the same features; the normalisation statistics are then fitted on (and
stored for) this vector.

    state_input(joints, config) -> (..., config.state_input_dim)
        [swing, boom, stick, bucket] [rad]                      always
        [tip x, tip y, tip z] [m], base frame                   with tip_input (forward kinematics)

The kinematics are the machine's (``exact.machine.params.load_excavator``, the default machine file, as the
simulator and the scripted operators use); a policy trained with ``tip_input`` for another machine needs that
machine's file in the same place.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from exact.machine import kinematics
from exact.machine.params import load_excavator


@lru_cache(maxsize=1)
def _machine() -> Any:
    return load_excavator()


def state_input(joints: np.ndarray, config: Any) -> np.ndarray:
    """Measured joints (..., state_dim) [rad] -> the policy's state vector (..., config.state_input_dim)."""
    q = np.asarray(joints, dtype=np.float64)
    if q.shape[-1] != config.state_dim:
        raise ValueError(f'joints: expected {config.state_dim} values per state, got shape {q.shape}')
    if not getattr(config, 'tip_input', False):
        return q
    tip = kinematics.bucket_tip(_machine(), q)  # (..., 3) [m]
    return np.concatenate([q, tip], axis=-1)


__all__ = ['state_input']
