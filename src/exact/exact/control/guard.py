"""Safety at the policy's output: stale inputs and unusable actions, as pure logic with explicit time.

The onboard policy node asks :class:`InputGuard` every control step whether all inputs it needs are fresh. An
input is fresh while ``now - stamp <= max_age`` for it (the sample time in its header, on the node's clock); one
that never arrived or is older makes the step *stale*, and :func:`safe_action` then outputs the hold action
instead of the policy's: neutral valves (8190: the joints stop, the hydraulics lock) for valve tasks, the last
measured joint positions (hold position) for joint-target tasks. :func:`safe_action` also turns every policy
output into something the machine accepts: valve commands rounded and clamped to 0..16380, joint targets
clipped to the joint limits, NaN/inf replaced by the hold action; what it changed is returned so the node can
count and report it. Nothing here reads a clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from exact.constants import NEUTRAL, VALVE_MAX, VALVE_MIN


@dataclass(frozen=True)
class GuardConfig:
    """Input ages [s] beyond which the policy's output is not used.

    Attributes:
        max_age: input name -> largest accepted age [s] (e.g. {'joints': 0.25, 'camera': 0.5}).
        max_future: largest accepted stamp in the future of ``now`` [s] (clock skew); beyond it the input is stale.
    """

    max_age: dict[str, float] = field(default_factory=lambda: {'joints': 0.25, 'camera': 0.5})
    max_future: float = 0.05

    def __post_init__(self) -> None:
        if not self.max_age:
            raise ValueError('max_age: name at least one input')
        for name, age in self.max_age.items():
            if not (isinstance(age, (int, float)) and math.isfinite(age) and age > 0):
                raise ValueError(f'max_age.{name}: must be a finite number > 0 [s], got {age!r}')
        if not (math.isfinite(self.max_future) and self.max_future >= 0):
            raise ValueError(f'max_future: must be >= 0 [s], got {self.max_future!r}')


@dataclass(frozen=True)
class GuardCheck:
    """Result of :meth:`InputGuard.check`."""

    fresh: bool  #: every input is within its age
    ages: dict[str, float]  #: input -> age [s] (inf if never received)
    stale: tuple[str, ...]  #: inputs that are missing, too old or from the future

    def describe(self) -> str:
        if self.fresh:
            return 'inputs fresh'
        parts = []
        for n in self.stale:
            a = self.ages[n]
            parts.append(f'{n} never received' if math.isinf(a) else
                         f'{n} {a:.3f} s old' if a >= 0 else f'{n} stamped {-a:.3f} s in the future')
        return 'stale inputs: ' + ', '.join(parts)


class InputGuard:
    """Tracks the newest stamp of each input; ``check(now)`` says whether all are fresh."""

    def __init__(self, config: GuardConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self._stamps: dict[str, float] = {}
        self.stale_steps = 0
        self.checks = 0

    def update(self, name: str, stamp: float) -> None:
        """Record a sample of input ``name`` with header stamp ``stamp`` [s]; older-than-newest stamps are ignored."""
        if name not in self.config.max_age:
            raise KeyError(f'unknown input {name!r}; configured: {sorted(self.config.max_age)}')
        if not math.isfinite(stamp):
            return
        if stamp > self._stamps.get(name, -math.inf):
            self._stamps[name] = float(stamp)

    def check(self, now: float) -> GuardCheck:
        ages = {n: (now - self._stamps[n]) if n in self._stamps else math.inf for n in self.config.max_age}
        stale = tuple(n for n, a in ages.items()
                      if not (-self.config.max_future <= a <= self.config.max_age[n]))
        self.checks += 1
        if stale:
            self.stale_steps += 1
        return GuardCheck(not stale, ages, stale)


@dataclass(frozen=True)
class ActionFlags:
    """What :func:`safe_action` changed."""

    held: bool  #: the hold action was output (stale inputs or a non-finite action)
    non_finite: bool  #: the policy produced NaN/inf
    clamped: bool  #: at least one value was clamped to the valve range or the joint limits


def safe_action(action: np.ndarray | None, mode: str, fresh: bool, joints: np.ndarray | None = None,
                joint_min: np.ndarray | None = None, joint_max: np.ndarray | None = None
                ) -> tuple[np.ndarray, ActionFlags]:
    """The action to send: the policy's (made valid) when ``fresh``, else the hold action.

    Args:
        action: policy output (4,) [counts] or [rad], or None when no prediction was made.
        mode: 'valve' or 'joint'.
        fresh: all inputs fresh (:meth:`InputGuard.check`).
        joints: last measured joints (4,) [rad]: the hold position in joint mode (required there).
        joint_min, joint_max: joint limits (4,) [rad] for clipping joint targets (None: no clipping).

    Returns:
        (action (4,) float64, flags). Valve actions are integral counts in [0, 16380].
    """
    if mode not in ('valve', 'joint'):
        raise ValueError(f"mode must be 'valve' or 'joint', got {mode!r}")
    if mode == 'joint':
        if joints is None or not np.all(np.isfinite(np.asarray(joints, dtype=np.float64))):
            raise ValueError('joint mode needs the finite measured joints as the hold position')
        hold = np.asarray(joints, dtype=np.float64).reshape(4).copy()
    else:
        hold = np.full(4, float(NEUTRAL))
    a = None if action is None else np.asarray(action, dtype=np.float64).reshape(4)
    non_finite = a is not None and not bool(np.all(np.isfinite(a)))
    if not fresh or a is None or non_finite:
        return hold, ActionFlags(True, non_finite, False)
    if mode == 'valve':
        out = np.clip(np.rint(a), VALVE_MIN, VALVE_MAX)
        clamped = bool(np.any(out != np.rint(a)))
    else:
        lo = -np.inf if joint_min is None else np.asarray(joint_min, dtype=np.float64)
        hi = np.inf if joint_max is None else np.asarray(joint_max, dtype=np.float64)
        out = np.clip(a, lo, hi)
        clamped = bool(np.any(out != a))
    return out, ActionFlags(False, False, clamped)
