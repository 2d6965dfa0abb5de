"""How a person drives an excavator over the remote control, as a model: delay, pace, noise, pauses.

A :class:`HumanHand` turns "move the joints towards these positions" into lever (valve) commands the way an
operator does: it sees the machine a reaction time late, pushes the levers proportionally to how far the joints
still have to go (up to a personal pace, never trying for more than the machine gives), knows roughly where
the valves' dead zones are and pushes past them, and its hand is neither instant nor steady (a first-order lag
and tremor noise on every lever). Every episode draws its own personality from :class:`HumanConfig`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from exact.constants import NEUTRAL, VALVE_MAX, VALVE_MIN
from exact.control.servo import ValveMap


@dataclass(frozen=True)
class HumanConfig:
    """Operator model. Ranges ``(lo, hi)`` are drawn uniformly per episode.

    Attributes:
        reaction_s: perception delay [s].
        pace: fraction of each joint's full speed the operator goes for.
        gain: proportional gain [1/s]: wanted speed = gain * remaining joint error.
        lever_tau_s: time constant of the hand on the lever [s].
        tremor: std of the lever noise, fraction of full deflection.
        tremor_corr_s: correlation time of the tremor [s].
        pause_s: hesitation between two phases of the task [s].
        dead_zone_guess: multiplies the true dead zone: what the operator believes it to be.
        fine_scale: gain and pace factor during final positioning.
        anticipation_s: the operator extrapolates the motion it sees this far ahead [s] (it knows the machine
            reacts late and coasts), which keeps its corrections from oscillating.
        push_rate: how fast the operator pushes a stalled lever further [fraction of full deflection per s].
        push_threshold: ... when the joint is still this far from its goal [rad].
    """

    reaction_s: tuple[float, float] = (0.2, 0.4)
    pace: tuple[float, float] = (0.30, 0.45)
    gain: tuple[float, float] = (1.0, 1.5)
    lever_tau_s: tuple[float, float] = (0.15, 0.3)
    tremor: tuple[float, float] = (0.01, 0.03)
    tremor_corr_s: float = 0.5
    pause_s: tuple[float, float] = (0.3, 1.2)
    dead_zone_guess: tuple[float, float] = (0.9, 1.1)
    fine_scale: float = 0.5
    anticipation_s: tuple[float, float] = (0.5, 0.7)
    push_rate: float = 0.2
    push_threshold: float = 0.05


class HumanHand:
    """One operator for one episode (``reset`` draws a new personality)."""

    def __init__(self, valve_map: ValveMap, config: HumanConfig | None = None, dt: float = 0.1) -> None:
        self.map = valve_map
        self.config = config if config is not None else HumanConfig()
        self.dt = dt
        self._full = valve_map.max_speed()
        self._dz = valve_map.dead_zone()

    def reset(self, rng: np.random.Generator, q0: np.ndarray) -> None:
        c = self.config
        u = lambda r: float(rng.uniform(*r))  # noqa: E731
        self.rng = rng
        self.delay_steps = max(0, int(round(u(c.reaction_s) / self.dt)))
        self.pace = np.array([u(c.pace) for _ in range(4)])
        self.gain = u(c.gain)
        self.tau = u(c.lever_tau_s)
        self.tremor_std = u(c.tremor)
        self.dz_belief = self._dz * u(c.dead_zone_guess)
        self.anticipation = u(c.anticipation_s)
        self._vel = np.zeros(4)
        self._push = np.zeros(4)
        self._seen: deque[np.ndarray] = deque([np.asarray(q0, dtype=np.float64)] * (self.delay_steps + 1),
                                              maxlen=self.delay_steps + 1)
        self.lever = np.zeros(4)
        self._tremor = np.zeros(4)

    def pause_steps(self) -> int:
        """A hesitation between two phases [steps]."""
        return int(round(self.rng.uniform(*self.config.pause_s) / self.dt))

    def perceive(self, q_measured: np.ndarray) -> np.ndarray:
        """Record the current measurement; return what the operator sees now (a reaction time ago)."""
        prev = self._seen[0]
        self._seen.append(np.asarray(q_measured, dtype=np.float64))
        seen = self._seen[0]
        self._vel = 0.6 * self._vel + 0.4 * (seen - prev) / self.dt
        return seen

    def predicted(self, q_seen: np.ndarray) -> np.ndarray:
        """Where the operator expects the joints to be once its lever change acts (seen + velocity * lead)."""
        return q_seen + self._vel * self.anticipation

    def wanted_lever(self, q_seen: np.ndarray, q_goal: np.ndarray, active: np.ndarray | None = None,
                     tolerance: np.ndarray | float = 0.01, fine: bool = False, pace: float = 1.0) -> np.ndarray:
        """Lever fractions (-1..1, sign = valve direction) to move the seen joints towards ``q_goal``.

        ``fine``: final positioning, the operator goes slower and more gently (half gain and pace); ``pace``
        multiplies the operator's own pace (never beyond full speed).
        """
        err = np.asarray(q_goal) - self.predicted(q_seen)
        scale = self.config.fine_scale if fine else 1.0
        vmax = scale * np.minimum(1.0, pace * self.pace) * self._full
        v = np.clip(scale * self.gain * err, -vmax, vmax)
        v = np.where(np.abs(err) < tolerance, 0.0, v)
        if active is not None:
            v = np.where(active, v, 0.0)
        counts = self.map.command(v)
        lever = (counts - NEUTRAL) / NEUTRAL
        # a joint that should move but does not (the lever sits in the dead zone): the operator pushes harder,
        # a little more every step, until it moves
        stalled = (v != 0.0) & (np.abs(self._vel) < 0.01) & (np.abs(err) > self.config.push_threshold)
        self._push = np.where(stalled, np.minimum(self._push + self.config.push_rate * self.dt, 0.15), 0.0)
        lever = np.where(v != 0.0, np.sign(lever) * (np.abs(lever) + self._push), lever)
        # the operator's belief of the dead zone, not the calibrated one
        moving = np.abs(lever) > 1e-6
        true_dz = self._dz
        mag = np.abs(lever)
        believed = np.where(moving, self.dz_belief + (mag - true_dz) * (1 - self.dz_belief) / np.maximum(
            1e-6, 1 - true_dz), 0.0)
        return np.sign(lever) * np.clip(believed, 0.0, 1.0)

    def hand(self, wanted: np.ndarray) -> np.ndarray:
        """Valve counts (4,) after the hand's lag and tremor."""
        a = self.dt / (self.tau + self.dt)
        self.lever = self.lever + a * (np.asarray(wanted) - self.lever)
        rho = np.exp(-self.dt / self.config.tremor_corr_s)
        self._tremor = rho * self._tremor + np.sqrt(1 - rho**2) * self.rng.normal(0.0, self.tremor_std, 4)
        # tremor only while a lever is held away from neutral (a released lever springs back to neutral)
        held = np.abs(self.lever) > 0.02
        lever = np.where(held, self.lever + self._tremor, 0.0)
        return np.clip(np.rint(NEUTRAL + NEUTRAL * lever), VALVE_MIN, VALVE_MAX)
