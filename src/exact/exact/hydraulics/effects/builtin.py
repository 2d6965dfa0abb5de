"""Built-in physical effects, each registered under its YAML ``type`` name.

Command stage (x = valve deviation from neutral d = V - 8190 [counts]), in the usual order:

- ``delay``: transport delay, any value (interpolated between control steps).
- ``lag``: first-order spool lag (time constant).
- ``slew``: spool slew-rate limit (full deflections per second).
- ``dead_zone``: spool overlap around neutral (continuous, rescaled variant).

Velocity stage (x = joint velocity [rad/s] after the Eq. 1 line), in the usual order:

- ``saturation``: maximum |velocity| (hard clip or tanh).
- ``asymmetry``: separate gain for positive and negative motion (area ratio, gravity).
- ``payload``: gain falls (or rises) linearly with payload, per direction (signal ``payload``).
- ``oil_temperature``: gain follows the oil viscosity (signal ``oil_temperature`` [degC]).
- ``geometry``: gain as a Fourier series of the joint's own angle.
- ``flow_sharing``: joints on one pump are scaled down together when their total flow demand exceeds it.
- ``leak``: a constant drift of the joint, at any command and at neutral too (worn piston seals).

Measurement stage (x = joint position [rad]):

- ``noise``: seeded Gaussian sensor noise on the measured positions.

The model applies effects in the order of its YAML list (command effects first, then velocity effects, then
measurement effects); the order above is the physical one used by ``params/plants/realistic.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.signal import lfilter

from exact.hydraulics.effects.base import FULL, Effect, Param, register_effect
from exact.hydraulics.signals import Signals

_J = np.arange(4)


# ============================================================================ command stage
@register_effect
class Delay(Effect):
    """Input (transport) delay of ``delay_s`` [s], any value (not only whole control steps); neutral before start.

    With delay_s = (k + f) * dt (k whole steps, 0 <= f < 1) and the command held over each step (zero-order hold),
    the delayed command acts for the fraction 1 - f of step n as d[n - k] and for f as d[n - k - 1], so the
    model takes their average: d_out[n] = (1 - f) * d[n - k] + f * d[n - k - 1] (linear interpolation between
    control steps; f = 0 is exactly the whole-step shift d[n - k]). ``delay_s`` is continuous (fitted as such);
    its error has a local minimum near every whole step, so fits sweep it over ``ValveModel.param_grid`` first
    (``Param.sweep``). Changing it resets the delay line.
    """

    type_name: ClassVar[str] = 'delay'
    stage: ClassVar[str] = 'command'
    uses_position: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = (
        Param('delay_s', 0.0, 0.0, 2.0, unit='s', doc='command-to-flow delay (interpolated between control steps)',
              sweep=True),
    )

    def prepare(self) -> None:
        steps = self.p.delay_s / self.dt
        whole = np.rint(steps)
        near = np.abs(steps - whole) < 1e-9  # 0.3 / 0.1 = 2.9999999999999996 is 3 whole steps
        self._k = np.where(near, whole, np.floor(steps)).astype(int)
        self._f = np.where(near, 0.0, np.clip(steps - self._k, 0.0, 1.0))
        self._len = int(self._k.max()) + 2
        self.reset()

    def reset(self) -> None:
        self._hist = np.zeros((self._len, 4))
        self._ptr = 0

    def step(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        self._ptr = (self._ptr + 1) % self._len
        self._hist[self._ptr] = x
        a = self._hist[(self._ptr - self._k) % self._len, _J]
        b = self._hist[(self._ptr - self._k - 1) % self._len, _J]
        return (1.0 - self._f) * a + self._f * b

    def batch(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        out = np.zeros_like(x)
        for j, (k, f) in enumerate(zip(self._k, self._f)):
            a, b = _shifted(x[:, j], k), _shifted(x[:, j], k + 1)
            out[:, j] = (1.0 - f) * a + f * b
        return out


def _shifted(col: np.ndarray, k: int) -> np.ndarray:
    """col delayed by k whole steps, zeros (neutral) before the start."""
    if k == 0:
        return col
    out = np.zeros_like(col)
    if k < len(col):
        out[k:] = col[:-k]
    return out


@register_effect
class SpoolLag(Effect):
    """First-order spool lag, exact (zero-order-hold) discretisation of tau * dy/dt = d - y.

    y[n] = alpha * d[n] + (1 - alpha) * y[n-1], alpha = 1 - exp(-dt / tau): y[n] is the spool position at the
    end of step n, so a step command reaches 1 - exp(-1) = 63.2 % after tau / dt steps (index tau/dt - 1).
    tau_s = 0 is no lag. Batch form: ``scipy.signal.lfilter`` (same arithmetic as the step form).
    """

    type_name: ClassVar[str] = 'lag'
    stage: ClassVar[str] = 'command'
    uses_position: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = (
        Param('tau_s', 0.0, 0.0, 5.0, unit='s', doc='spool time constant (63 % of a command step)'),
    )

    def prepare(self) -> None:
        tau = self.p.tau_s
        with np.errstate(divide='ignore'):
            self._c = np.where(tau > 0, np.exp(-self.dt / np.where(tau > 0, tau, 1.0)), 0.0)
        self._alpha = 1.0 - self._c
        if not hasattr(self, '_y'):
            self.reset()

    def reset(self) -> None:
        self._y = np.zeros(4)

    def step(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        self._y = self._alpha * x + self._c * self._y
        return self._y.copy()

    def batch(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        out = np.empty_like(x)
        for j in range(4):
            if self._c[j] == 0.0:
                out[:, j] = x[:, j]
            else:
                out[:, j] = lfilter([self._alpha[j]], [1.0, -self._c[j]], x[:, j])
        return out


@register_effect
class SlewLimit(Effect):
    """Spool slew-rate limit: the command follows its target at most ``max_rate`` full deflections per second.

    y[n] = y[n-1] + clip(d[n] - y[n-1], -m, m), m = max_rate * 8190 * dt. max_rate = 2 is neutral-to-full in
    0.5 s. A nonlinear recursion: the batch form is a scalar loop (~1 ms per 1000 samples x 4 joints); prefer
    ``lag`` where fitting speed matters.
    """

    type_name: ClassVar[str] = 'slew'
    stage: ClassVar[str] = 'command'
    uses_position: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = (
        Param('max_rate', 2.0, 0.01, 1000.0, unit='1/s', doc='full deflections per second'),
    )

    def prepare(self) -> None:
        self._m = self.p.max_rate * FULL * self.dt
        if not hasattr(self, '_y'):
            self.reset()

    def reset(self) -> None:
        self._y = np.zeros(4)

    def step(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        self._y = self._y + np.clip(x - self._y, -self._m, self._m)
        return self._y.copy()

    def batch(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        out = np.empty_like(x)
        for j in range(4):
            m = float(self._m[j])
            y = 0.0
            col = []
            for target in x[:, j].tolist():
                dy = target - y
                y = y + (m if dy > m else -m if dy < -m else dy)
                col.append(y)
            out[:, j] = col
        return out


@register_effect
class DeadZone(Effect):
    """Spool overlap around neutral: no flow while |d| <= width * 8190.

    Continuous variant, rescaled: d_out = sign(d) * max(|d| - w * 8190, 0) / (1 - w). Flow starts from zero
    at the edge of the dead zone (a real spool's metering edge opens gradually, so there is no jump) and
    full deflection still gives full flow, so the Eq. 1 gain keeps meaning "speed at full command" and the
    dead-zone width and the gain are separate fit parameters.
    """

    type_name: ClassVar[str] = 'dead_zone'
    stage: ClassVar[str] = 'command'
    uses_position: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = (
        Param('width', 0.0, 0.0, 0.9, unit='fraction of full command', doc='half-width of the dead zone'),
    )

    def prepare(self) -> None:
        self._t = self.p.width * FULL
        self._k = 1.0 / (1.0 - self.p.width)

    def apply(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        return np.sign(x) * (np.maximum(np.abs(x) - self._t, 0.0) * self._k)


# ============================================================================ velocity stage
@dataclass(frozen=True)
class SaturationOptions:
    """Settings of ``saturation``.

    Attributes:
        shape: 'hard': v = clip(v, -max_speed, max_speed) (exact bound; real valves are flat above ~65 %
            opening); 'tanh': v = max_speed * tanh(v / max_speed) (smooth, slope 1 at zero, for gradient fits).
    """

    shape: str = 'hard'

    def __post_init__(self) -> None:
        if self.shape not in ('hard', 'tanh'):
            raise ValueError(f"shape: {self.shape!r} is not 'hard' or 'tanh'")


@register_effect
class Saturation(Effect):
    """Maximum joint speed |v| <= max_speed [rad/s] (valve flow limit); hard clip by default, or tanh."""

    type_name: ClassVar[str] = 'saturation'
    stage: ClassVar[str] = 'velocity'
    uses_position: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = (
        Param('max_speed', 1.0, 1e-3, 20.0, unit='rad/s', doc='largest |velocity|'),
    )
    Options: ClassVar[type] = SaturationOptions

    def apply(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        m = self.p.max_speed
        if self.options.shape == 'tanh':
            return m * np.tanh(x / m)
        return np.clip(x, -m, m)


@register_effect
class Asymmetry(Effect):
    """Direction-dependent gain: v * gain_pos for v > 0, v * gain_neg for v < 0.

    Causes: the rod side of a cylinder has less area than the piston side (same flow, different speed), and
    gravity helps lowering (boom down) and resists lifting.
    """

    type_name: ClassVar[str] = 'asymmetry'
    stage: ClassVar[str] = 'velocity'
    uses_position: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = (
        Param('gain_pos', 1.0, 0.0, 5.0, unit='-', doc='gain for positive velocity'),
        Param('gain_neg', 1.0, 0.0, 5.0, unit='-', doc='gain for negative velocity'),
    )

    def apply(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        return np.where(x > 0, x * self.p.gain_pos, x * self.p.gain_neg)


@register_effect
class Payload(Effect):
    """Payload dependence: v * max(0, 1 - k * payload), k = k_pos for v > 0 and k_neg for v < 0.

    The payload is passed to the model per step ([m^3] of soil or [kg], ``ValveModel.payload_unit``). Set k > 0
    for the lifting direction of a joint (the load slows it: the relief pressure limits the flow); k < 0
    makes a direction faster with load (gravity-assisted lowering); 0 is no effect.
    """

    type_name: ClassVar[str] = 'payload'
    stage: ClassVar[str] = 'velocity'
    uses_position: ClassVar[bool] = False
    inputs: ClassVar[tuple[str, ...]] = ('payload',)
    params: ClassVar[tuple[Param, ...]] = (
        Param('k_pos', 0.0, -1.0, 10.0, unit='1/payload unit', doc='relative slow-down per payload, v > 0'),
        Param('k_neg', 0.0, -1.0, 10.0, unit='1/payload unit', doc='relative slow-down per payload, v < 0'),
    )

    def apply(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        k = np.where(x > 0, self.p.k_pos, self.p.k_neg)
        return x * np.maximum(1.0 - k * s.payload, 0.0)


@dataclass(frozen=True)
class OilTemperatureOptions:
    """Settings of ``oil_temperature`` (properties of the oil and the reference, not fitted).

    Attributes:
        ref_c: Reference temperature [degC] at which the gain is exactly 1 (the base line's speeds hold there):
            the machine's operating temperature (the virtual excavator's thermostat, 50 degC).
        beta: Viscosity-temperature coefficient of the oil [1/K] in Reynolds' law nu(T) = nu_ref exp(-beta (T -
            ref_c)); ISO VG 46 mineral oil (46 cSt at 40 degC, 6.8 cSt at 100 degC): ln(46 / 6.8) / 60 = 0.032.
    """

    ref_c: float = 50.0
    beta: float = 0.032

    def __post_init__(self) -> None:
        if not -40.0 <= self.ref_c <= 150.0:
            raise ValueError(f'ref_c: {self.ref_c} degC outside [-40, 150]')
        if not 0.0 < self.beta < 1.0:
            raise ValueError(f'beta: {self.beta} 1/K must be in (0, 1)')


@register_effect
class OilTemperature(Effect):
    """Oil-temperature (viscosity) dependence: v * (nu(T) / nu_ref) ** -n = v * exp(n * beta * (T - ref_c)).

    Cold oil is viscous: the pressure lost in hoses, pilot lines and valve passages rises and the joints move
    slower for the same command, by tens of percent from a cold start; warm oil the other way. The speed is taken
    to scale with the viscosity to the power -n (n per joint, fitted; 0 = no dependence), the viscosity following
    Reynolds' exponential law with the oil's ``beta`` (options). With n = 0.3 and ISO VG 46, the speed at 15 degC
    is exp(-0.3 * 0.032 * 35) = 0.71 of that at 50 degC, at 70 degC 1.21. At T = ``ref_c`` the gain is exactly 1.
    Input signal ``oil_temperature`` [degC]; without one it is evaluated at ``ref_c`` (neutral).
    """

    type_name: ClassVar[str] = 'oil_temperature'
    stage: ClassVar[str] = 'velocity'
    uses_position: ClassVar[bool] = False
    inputs: ClassVar[tuple[str, ...]] = ('oil_temperature',)
    params: ClassVar[tuple[Param, ...]] = (
        Param('n', 0.0, -3.0, 3.0, unit='-', doc='speed ~ viscosity ** -n (0: no temperature dependence)'),
    )
    Options: ClassVar[type] = OilTemperatureOptions

    def prepare(self) -> None:
        self._k = self.p.n * self.options.beta

    def gain(self, temperature: np.ndarray) -> np.ndarray:
        """The gain (..., 4) at oil temperatures (..., 1) [degC]."""
        return np.exp(self._k * (temperature - self.options.ref_c))

    def apply(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        return x * self.gain(s.oil_temperature)

    def signal_default(self, name: str) -> float | None:
        return self.options.ref_c if name == 'oil_temperature' else None


@register_effect
class Geometry(Effect):
    """Joint-angle dependence: v * max(0, 1 + c1 cos q + s1 sin q + c2 cos 2q + s2 sin 2q), q the joint's angle.

    Models the changing lever arm of a cylinder over the joint's range (and, for swing, nothing physical:
    leave it out). Angles in the convention of the positions passed to the model [rad].
    """

    type_name: ClassVar[str] = 'geometry'
    stage: ClassVar[str] = 'velocity'
    uses_position: ClassVar[bool] = True
    params: ClassVar[tuple[Param, ...]] = (
        Param('c1', 0.0, -2.0, 2.0, unit='-', doc='cos(q) coefficient'),
        Param('s1', 0.0, -2.0, 2.0, unit='-', doc='sin(q) coefficient'),
        Param('c2', 0.0, -2.0, 2.0, unit='-', doc='cos(2q) coefficient'),
        Param('s2', 0.0, -2.0, 2.0, unit='-', doc='sin(2q) coefficient'),
    )

    def gain(self, q: np.ndarray) -> np.ndarray:
        """The angle-dependent gain (..., 4) at positions q (..., 4) [rad]."""
        p = self.p
        g = 1.0 + p.c1 * np.cos(q) + p.s1 * np.sin(q) + p.c2 * np.cos(2.0 * q) + p.s2 * np.sin(2.0 * q)
        return np.maximum(g, 0.0)

    def apply(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        return x * self.gain(q)


@register_effect
class FlowSharing(Effect):
    """Joints fed by one pump: when their total flow demand exceeds the pump, all of them slow down together.

    demand = sum_j lpm_per_rad_s_j * |v_j| over the listed joints [L/min]; if demand > pump_lpm every listed
    joint's velocity is scaled by pump_lpm / demand. One joint alone under capacity is unaffected. Joints not
    listed take no flow from this pump.
    """

    type_name: ClassVar[str] = 'flow_sharing'
    stage: ClassVar[str] = 'velocity'
    uses_position: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = (
        Param('pump_lpm', 430.0, 1.0, 10000.0, unit='L/min', doc='pump capacity', per_joint=False),
        Param('lpm_per_rad_s', None, 0.0, 100000.0, unit='L/min per rad/s', doc='flow the joint needs per rad/s'),
    )

    def prepare(self) -> None:
        self._c = np.where(self.mask, self.p.lpm_per_rad_s, 0.0)

    def demand(self, v: np.ndarray) -> np.ndarray:
        """Total flow demand (...,) [L/min] of velocities v (..., 4) [rad/s]."""
        f = np.abs(v) * self._c
        return f[..., 0] + f[..., 1] + f[..., 2] + f[..., 3]

    def apply(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        pump = self.p.pump_lpm
        return x * (pump / np.maximum(self.demand(x)[..., None], pump))  # exactly 1 at or under capacity


@register_effect
class Leak(Effect):
    """Cylinder drift: the joint moves at a constant ``drift`` [rad/s] whatever the valve does, neutral included.

    Oil passes a worn piston seal (or a leaking holding valve) from the side the arm's weight loads, so the
    boom sinks and the stick drifts out; a closed-centre valve blocks its lines at neutral but not the leak.
    It is what a cylinder drift test measures (levers at neutral, arm raised, position over minutes). Added
    after the pump (leakage is not pump flow) and after the saturation (the valve's limit does not clip it).
    The swing is held by its parking brake at neutral, so the workbench tries it on boom, stick and bucket.
    """

    type_name: ClassVar[str] = 'leak'
    stage: ClassVar[str] = 'velocity'
    uses_position: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = (
        Param('drift', 0.0, -0.1, 0.1, unit='rad/s', doc='constant joint speed of the leak (sign: the way it moves)'),
    )

    def apply(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        return x + self.p.drift


# ============================================================================ measurement stage
@dataclass(frozen=True)
class NoiseOptions:
    """Settings of ``noise``.

    Attributes:
        seed: Seed of the noise generator; ``ValveModel.reset()`` restarts the same sequence.
    """

    seed: int = 0

    def __post_init__(self) -> None:
        if self.seed < 0:
            raise ValueError(f'seed: must be >= 0, got {self.seed}')


@register_effect
class SensorNoise(Effect):
    """Gaussian noise of std [rad] on the measured joint positions (``ValveModel.measure``), never on the motion.

    Draws one standard normal per joint and sample, row by row, from a generator seeded with
    ``options.seed``: N calls with (4,) give the same numbers as one call with (N, 4).
    """

    type_name: ClassVar[str] = 'noise'
    stage: ClassVar[str] = 'measurement'
    uses_position: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = (
        Param('std', 0.0, 0.0, 1.0, unit='rad', doc='standard deviation of the position noise'),
    )
    Options: ClassVar[type] = NoiseOptions

    def reseed(self, seed: int) -> None:
        """Restart the noise from ``seed`` instead of the configured one (a new episode, say)."""
        self._rng = np.random.default_rng(seed)

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.options.seed)

    def apply(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        return x + self.p.std * self._rng.standard_normal(x.shape)
