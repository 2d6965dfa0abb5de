"""From a wanted joint velocity to a valve command, and joint-position tracking through the hydraulics.

:class:`ValveMap` is the calibration a machine (or an experienced operator) has of its valves: for each joint
and direction, the steady joint speed reached at each lever fraction, measured by probing a valve model one
joint at a time. Inverting it gives the valve command for a wanted speed, dead zone and saturation included.

:class:`JointTracker` is the joint-position controller of the joint-control task (``dig_dump_return``): a
proportional law on the position error plus the target's own velocity as feed-forward, turned into valve
commands by the :class:`ValveMap`. The same tracker serves the scripted operator, the closed-loop evaluation of a
joint-target policy and the simulated-excavator node.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exact.constants import NEUTRAL
from exact.hydraulics import ValveModel

#: lever fractions at which the valve map is probed
FRACTIONS = np.linspace(0.0, 1.0, 51)


@dataclass
class ValveMap:
    """Steady speed per lever fraction, per joint and direction.

    Attributes:
        fractions: (F,) lever fractions 0..1 of full deflection.
        speed_pos: (4, F) speed [rad/s] (signed) for commands above neutral (V = 8190 + f * 8190).
        speed_neg: (4, F) speed [rad/s] (signed) for commands below neutral (V = 8190 - f * 8190).
    """

    fractions: np.ndarray
    speed_pos: np.ndarray
    speed_neg: np.ndarray

    @classmethod
    def probe(cls, model: ValveModel, settle_steps: int = 30, fractions: np.ndarray = FRACTIONS) -> ValveMap:
        """Measure the map on ``model`` (a copy): one joint at a time, constant command, no payload."""
        m = model.copy()
        pos = np.zeros((4, len(fractions)))
        neg = np.zeros((4, len(fractions)))
        for j in range(4):
            for sign, out in ((1.0, pos), (-1.0, neg)):
                valves = np.full((len(fractions) * settle_steps, 4), float(NEUTRAL))
                for k, f in enumerate(fractions):
                    valves[k * settle_steps:(k + 1) * settle_steps, j] = NEUTRAL + sign * f * NEUTRAL
                # each fraction starts from neutral: run them as separate short sequences
                for k in range(len(fractions)):
                    seq = valves[k * settle_steps:(k + 1) * settle_steps]
                    qd = m.predict_velocity(seq, np.zeros((settle_steps, 4)), 0.0)
                    out[j, k] = qd[-1, j]
        return cls(np.asarray(fractions, dtype=np.float64), pos, neg)

    def full_speed(self) -> tuple[np.ndarray, np.ndarray]:
        """(speed at full command above neutral (4,), below neutral (4,)) [rad/s], signed."""
        return self.speed_pos[:, -1].copy(), self.speed_neg[:, -1].copy()

    def max_speed(self) -> np.ndarray:
        """Smaller of the two directions' full speeds per joint (4,) [rad/s]."""
        p, n = self.full_speed()
        return np.minimum(np.abs(p), np.abs(n))

    def dead_zone(self) -> np.ndarray:
        """Lever fraction below which the joint does not move, per joint (4,)."""
        out = np.zeros(4)
        for j in range(4):
            s = np.maximum(np.abs(self.speed_pos[j]), np.abs(self.speed_neg[j]))
            moving = np.nonzero(s > 1e-3 * max(s.max(), 1e-12))[0]
            out[j] = self.fractions[moving[0] - 1] if len(moving) and moving[0] > 0 else 0.0
        return out

    def command(self, velocity: np.ndarray) -> np.ndarray:
        """Valve counts (4,) that give the wanted joint velocities (4,) [rad/s] (saturating at full command)."""
        v = np.asarray(velocity, dtype=np.float64).reshape(4)
        out = np.full(4, float(NEUTRAL))
        for j in range(4):
            if v[j] == 0.0:
                continue
            for sign, table in ((1.0, self.speed_pos[j]), (-1.0, self.speed_neg[j])):
                if table[-1] * v[j] > 0:  # this direction moves the joint the wanted way
                    mag = np.abs(table)
                    # monotone envelope, first fraction at which the speed leaves zero
                    env = np.maximum.accumulate(mag)
                    start = int(np.argmax(env > 1e-3 * max(env[-1], 1e-12)))
                    lo = max(start - 1, 0)
                    f = np.interp(abs(v[j]), env[lo:], self.fractions[lo:])
                    out[j] = NEUTRAL + sign * f * NEUTRAL
                    break
        return out


@dataclass(frozen=True)
class TrackerConfig:
    """Joint-position tracking controller.

    Attributes:
        kp: proportional gain per joint [1/s]: wanted speed = kp * position error.
        feedforward: weight of the target's own velocity (0..1).
        max_speed_fraction: wanted speed limited to this fraction of the joint's full speed.
        tolerance: position error below which the joint is left at neutral [rad].
    """

    kp: tuple[float, ...] = (1.2, 1.5, 1.5, 1.8)
    feedforward: float = 1.0
    max_speed_fraction: float = 0.9
    tolerance: tuple[float, ...] = (0.004, 0.004, 0.004, 0.006)

    def __post_init__(self) -> None:
        if len(self.kp) != 4 or len(self.tolerance) != 4:
            raise ValueError('kp and tolerance need 4 values (swing, boom, stick, bucket)')
        if min(self.kp) <= 0 or not 0 < self.max_speed_fraction <= 1 or not 0 <= self.feedforward <= 1:
            raise ValueError('kp > 0, 0 < max_speed_fraction <= 1 and 0 <= feedforward <= 1 required')


class JointTracker:
    """Joint-position targets [rad] -> valve commands [counts] through a :class:`ValveMap`."""

    def __init__(self, valve_map: ValveMap, config: TrackerConfig | None = None, dt: float = 0.1) -> None:
        self.map = valve_map
        self.config = config if config is not None else TrackerConfig()
        self.dt = dt
        self._vmax = self.config.max_speed_fraction * valve_map.max_speed()
        self.reset()

    def reset(self) -> None:
        self._prev_target: np.ndarray | None = None

    def command(self, target: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Valve command (4,) [counts] driving measured joints ``q`` towards ``target`` (both (4,) [rad])."""
        target = np.asarray(target, dtype=np.float64).reshape(4)
        q = np.asarray(q, dtype=np.float64).reshape(4)
        c = self.config
        ff = np.zeros(4) if self._prev_target is None else (target - self._prev_target) / self.dt
        self._prev_target = target.copy()
        err = target - q
        v = np.asarray(c.kp) * err + c.feedforward * ff
        v = np.clip(v, -self._vmax, self._vmax)
        v = np.where(np.abs(err) < np.asarray(c.tolerance), c.feedforward * ff, v)
        v = np.where(np.abs(v) < 1e-4, 0.0, v)
        return self.map.command(v)
