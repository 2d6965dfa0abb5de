"""Fitting valve models to recorded data.

- ``fit_linear``: closed-form least squares of the Eq. 1 line per joint (what the paper did).
- ``fit_params``: any subset of a model's continuous parameters by ``scipy.optimize.least_squares`` on the
  one-step prediction error of ``ValveModel.predict_velocity`` over one or several recordings.
- ``sweep_param``: a discrete parameter (a delay) over its grid, optionally refitting others per value
  (like MATLAB's ``delayest``).

Data are ``FitData`` records; each recording is predicted from the reset state (valves at neutral), so
filters never run across the boundary of two recordings.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from exact.constants import CONTROL_PERIOD_S, JOINT_NAMES
from exact.hydraulics.base import UNITS
from exact.hydraulics.model import ValveModel


def _array(value: Any, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        want = '(' + ', '.join('N' if s is None else str(s) for s in shape) + (',)' if len(shape) == 1 else ')')
        raise ValueError(f'{name}: expected shape {want}, got {a.shape}')
    ok = np.isfinite(a)
    if not ok.all():
        raise ValueError(f'{name}: non-finite value at index {tuple(int(i) for i in np.argwhere(~ok)[0])}')
    return a


@dataclass(frozen=True)
class FitData:
    """One recording for fitting.

    Attributes:
        valve: Valve commands (N, 4) [counts].
        qdot: Measured joint velocities (N, 4) [rad/s] (``from_positions`` makes them from positions).
        q: Measured joint positions (N, 4) [rad] at which each command acts; needed by position-dependent
            effects.
        payload: Payload (N,) [model payload unit]; None = 0.
        weight: Per-sample weight (N,) or per sample and joint (N, 4), >= 0; 0 leaves a sample out (e.g. where
            a velocity is not valid). None = 1.
    """

    valve: np.ndarray
    qdot: np.ndarray
    q: np.ndarray | None = None
    payload: np.ndarray | None = None
    weight: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        valve = _array(self.valve, 'valve', (None, 4))
        n = len(valve)
        object.__setattr__(self, 'valve', valve)
        object.__setattr__(self, 'qdot', _array(self.qdot, 'qdot', (n, 4)))
        if self.q is not None:
            object.__setattr__(self, 'q', _array(self.q, 'q', (n, 4)))
        if self.payload is not None:
            object.__setattr__(self, 'payload', _array(self.payload, 'payload', (n,)))
        if self.weight is not None:
            w = np.asarray(self.weight, dtype=float)
            w = _array(w[:, None] if w.ndim == 1 else w, 'weight', (n, 4)) * np.ones((1, 4))
            if (w < 0).any():
                raise ValueError('weight: must be >= 0')
            object.__setattr__(self, 'weight', w)

    @classmethod
    def from_positions(cls, valve: Any, q: Any, dt: float = CONTROL_PERIOD_S, payload: Any = None,
                       weight: Any = None) -> FitData:
        """Velocities by forward difference qdot[n] = (q[n+1] - q[n]) / dt (the convention of
        ``ValveModel.simulate``); the last sample, which has no successor, is dropped."""
        q = _array(q, 'q', (None, 4))
        valve = _array(valve, 'valve', (len(q), 4))
        qdot = np.diff(q, axis=0) / dt
        cut = slice(0, len(q) - 1)
        return cls(valve[cut], qdot, q[cut], None if payload is None else np.asarray(payload, dtype=float)[cut],
                   None if weight is None else np.asarray(weight, dtype=float)[cut])


def fit_linear(valve: Any, qdot: Any, *, unit: str = 'rad_per_step', step_s: float = CONTROL_PERIOD_S,
               mask: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form least squares of qdot = (a * V + b) per joint, the form of ExACT Eq. 1.

    Args:
        valve: Valve commands (N, 4) [counts].
        qdot: Measured velocities (N, 4) [rad/s].
        unit: Unit of the returned a, b: 'rad_per_step' (as in ``BaseOptions``: qdot * step_s) or 'rad_per_s'.
        step_s: Step of the 'rad_per_step' unit [s].
        mask: Optional (N, 4) or (N,) bool: samples to use.

    Returns:
        a (4,) [unit/count] and b (4,) [unit], ready for ``base.<joint>.a`` / ``.b``.
    """
    if unit not in UNITS:
        raise ValueError(f'unit: {unit!r} is not one of {list(UNITS)}')
    valve = _array(valve, 'valve', (None, 4))
    y = _array(qdot, 'qdot', (len(valve), 4)) * (step_s if unit == 'rad_per_step' else 1.0)
    m = np.ones(valve.shape, bool) if mask is None else np.asarray(mask, bool)
    if m.ndim == 1:
        m = np.repeat(m[:, None], 4, axis=1)
    if m.shape != valve.shape:
        raise ValueError(f'mask: expected shape {valve.shape} or ({len(valve)},), got {m.shape}')
    a, b = np.empty(4), np.empty(4)
    for j, joint in enumerate(JOINT_NAMES):
        v, yj = valve[m[:, j], j], y[m[:, j], j]
        if len(v) < 2 or np.ptp(v) == 0:
            raise ValueError(f'fit_linear: joint {joint!r}: the valve command does not vary over the selected '
                             f'samples ({len(v)}): gain not identifiable')
        vc, yc = v - v.mean(), yj - yj.mean()
        a[j] = (vc @ yc) / (vc @ vc)
        b[j] = yj.mean() - a[j] * v.mean()
    return a, b


def _records(data: FitData | Sequence[FitData]) -> list[FitData]:
    recs = [data] if isinstance(data, FitData) else list(data)
    if not recs or not all(isinstance(r, FitData) for r in recs):
        raise ValueError('data: expected a FitData or a non-empty sequence of FitData')
    return recs


def residuals(model: ValveModel, data: FitData | Sequence[FitData]) -> np.ndarray:
    """Weighted one-step prediction errors (predicted - measured) [rad/s] of every record, flattened."""
    out = []
    for r in _records(data):
        e = model.predict_velocity(r.valve, r.q, r.payload) - r.qdot
        if r.weight is not None:
            e = e * np.sqrt(r.weight)
        out.append(e.ravel())
    return np.concatenate(out)


def rmse(model: ValveModel, data: FitData | Sequence[FitData]) -> np.ndarray:
    """Per-joint RMS of the one-step prediction error (4,) [rad/s] (samples with weight 0 left out)."""
    sq, n = np.zeros(4), np.zeros(4)
    for r in _records(data):
        e = model.predict_velocity(r.valve, r.q, r.payload) - r.qdot
        w = np.ones_like(e) if r.weight is None else r.weight
        sq += (w * e ** 2).sum(axis=0)
        n += w.sum(axis=0)
    return np.sqrt(sq / np.maximum(n, 1e-300))


@dataclass(frozen=True)
class FitResult:
    """Outcome of ``fit_params``.

    Attributes:
        model: Fitted copy of the model (the input model is not changed).
        names: Fitted parameter names.
        values: Fitted values, aligned with ``names``.
        cost: 0.5 * sum of squared weighted residuals [(rad/s)^2].
        rmse: Per-joint RMS one-step error (4,) [rad/s].
        success: Whether the optimiser reports convergence.
        message: The optimiser's message.
        nfev: Number of model evaluations.
    """

    model: ValveModel
    names: list[str]
    values: np.ndarray
    cost: float
    rmse: np.ndarray
    success: bool
    message: str
    nfev: int


def fit_params(model: ValveModel, which: str | Sequence[str] | None, data: FitData | Sequence[FitData], *,
               loss: str = 'linear', f_scale: float = 1.0, max_nfev: int | None = None) -> FitResult:
    """Least-squares fit of the selected continuous parameters on the one-step prediction error.

    Args:
        model: Start values and structure (not modified).
        which: Parameter names/patterns (``ValveModel.param_names``); None = every continuous parameter.
            Discrete parameters (delays) cannot be fitted here: glob patterns skip them, naming one is an
            error; sweep them with ``sweep_param``.
        data: One or several recordings.
        loss, f_scale, max_nfev: Passed to ``scipy.optimize.least_squares`` ('soft_l1' or 'huber' for outliers).

    Returns:
        ``FitResult`` with the fitted copy. Parameters are optimised relative to their start values (a zero
        start value is optimised as is), so gains of 1e-6 and time constants of 0.1 are equally well scaled.
    """
    recs = _records(data)
    fitted = model.copy()
    explicit = {which} if isinstance(which, str) else set(which or ())
    names = [n for n in fitted.param_names(which) if n in explicit or not fitted.param_spec(n).discrete]
    discrete = [n for n in names if fitted.param_spec(n).discrete]
    if discrete:
        raise ValueError(f'fit_params: {discrete} are discrete (whole control steps); sweep them with sweep_param')
    if not names:
        raise ValueError('fit_params: no parameters selected')
    x0 = fitted.get_params(names)
    lo, hi = fitted.param_bounds(names)
    scale = np.where(np.abs(x0) > 0, np.abs(x0), 1.0)

    def fun(z: np.ndarray) -> np.ndarray:
        fitted.set_params(np.clip(z * scale, lo, hi), names)
        return residuals(fitted, recs)

    res = least_squares(fun, x0 / scale, bounds=(lo / scale, hi / scale), loss=loss, f_scale=f_scale,
                        max_nfev=max_nfev, x_scale=1.0)
    values = np.clip(res.x * scale, lo, hi)
    fitted.set_params(values, names)
    fitted.reset()
    return FitResult(model=fitted, names=names, values=values, cost=float(res.cost), rmse=rmse(fitted, recs),
                     success=bool(res.success), message=str(res.message), nfev=int(res.nfev))


@dataclass(frozen=True)
class SweepResult:
    """Outcome of ``sweep_param``: candidate values, the cost of each, the best value and its model."""

    values: np.ndarray
    costs: np.ndarray
    best_value: float
    model: ValveModel


def sweep_param(model: ValveModel, name: str, data: FitData | Sequence[FitData], values: Any = None,
                refit: str | Sequence[str] | None = None) -> SweepResult:
    """Try every value of one parameter (default: the grid of a discrete one) and keep the cheapest.

    Args:
        model: Start model (not modified).
        name: Parameter to sweep, e.g. 'delay.boom.delay_s'.
        data: One or several recordings.
        values: Candidates; default ``model.param_grid(name)``.
        refit: Parameters refitted with ``fit_params`` for each candidate (None: none).
    """
    recs = _records(data)
    values = model.param_grid(name) if values is None else np.asarray(values, dtype=float)
    costs = np.empty(len(values))
    best: tuple[float, ValveModel | None] = (np.inf, None)
    for i, v in enumerate(values):
        m = model.copy()
        m.set_params({name: float(v)})
        if refit is not None:
            m = fit_params(m, refit, recs).model
        costs[i] = 0.5 * float(np.sum(residuals(m, recs) ** 2))
        if costs[i] < best[0]:
            best = (costs[i], m)
    i = int(np.argmin(costs))
    return SweepResult(values=values, costs=costs, best_value=float(values[i]), model=best[1])
