"""Fitting valve models to recorded data.

- ``fit_linear``: closed-form least squares of the Eq. 1 line per joint (what the paper did).
- ``least_squares``: the fitting engine, a bounded Levenberg-Marquardt (``levenberg_marquardt``) on
  finite-difference Jacobians that exploits joints fitted independently; ``fit_params`` and every fit of
  ``exact.workbench`` run on it.
- ``fit_params``: any subset of a model's continuous parameters on the one-step prediction error of
  ``ValveModel.predict_velocity`` over one or several recordings.
- ``sweep_param``: a parameter over a grid (a delay over the whole control steps, its default), optionally
  refitting others per value (like MATLAB's ``delayest``); ``fit_params`` then refines a delay continuously.

Data are ``FitData`` records; each recording is predicted from the reset state (valves at neutral), so
filters never run across the boundary of two recordings.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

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
        signals: Other measured signals by name, each (N,) (``exact.hydraulics.signals``), or None.
    """

    valve: np.ndarray
    qdot: np.ndarray
    q: np.ndarray | None = None
    payload: np.ndarray | None = None
    weight: np.ndarray | None = field(default=None)
    signals: dict[str, np.ndarray] | None = None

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
        if self.signals is not None:
            sig = {k: _array(v, f'signals[{k!r}]', (n,)) for k, v in self.signals.items()}
            object.__setattr__(self, 'signals', sig)

    @classmethod
    def from_positions(cls, valve: Any, q: Any, dt: float = CONTROL_PERIOD_S, payload: Any = None,
                       weight: Any = None, signals: dict[str, Any] | None = None) -> FitData:
        """Velocities by forward difference qdot[n] = (q[n+1] - q[n]) / dt (the convention of
        ``ValveModel.simulate``); the last sample, which has no successor, is dropped."""
        q = _array(q, 'q', (None, 4))
        valve = _array(valve, 'valve', (len(q), 4))
        qdot = np.diff(q, axis=0) / dt
        cut = slice(0, len(q) - 1)
        return cls(valve[cut], qdot, q[cut], None if payload is None else np.asarray(payload, dtype=float)[cut],
                   None if weight is None else np.asarray(weight, dtype=float)[cut],
                   None if signals is None else {k: np.asarray(v, dtype=float)[cut] for k, v in signals.items()})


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
        e = model.predict_velocity(r.valve, r.q, r.payload, r.signals) - r.qdot
        if r.weight is not None:
            e = e * np.sqrt(r.weight)
        out.append(e.ravel())
    return np.concatenate(out)


def rmse(model: ValveModel, data: FitData | Sequence[FitData]) -> np.ndarray:
    """Per-joint RMS of the one-step prediction error (4,) [rad/s] (samples with weight 0 left out)."""
    sq, n = np.zeros(4), np.zeros(4)
    for r in _records(data):
        e = model.predict_velocity(r.valve, r.q, r.payload, r.signals) - r.qdot
        w = np.ones_like(e) if r.weight is None else r.weight
        sq += (w * e ** 2).sum(axis=0)
        n += w.sum(axis=0)
    return np.sqrt(sq / np.maximum(n, 1e-300))


# ---------------------------------------------------------------------------------------------------------
# the fitting engine: bounded Levenberg-Marquardt on finite-difference Jacobians


@dataclass(frozen=True)
class Solution:
    """Outcome of ``least_squares``: the fitted copy and the optimiser's report.

    Attributes:
        model: Fitted copy of the model (reset; the input model is not changed).
        names: Fitted parameter names.
        cost: 0.5 * sum of squared residuals at the solution.
        nfev: Residual evaluations (Jacobians included).
        success: Whether the optimiser converged (False: iteration limit).
        message: How it stopped.
    """

    model: ValveModel
    names: list[str]
    cost: float
    nfev: int
    success: bool
    message: str


def least_squares(model: ValveModel, names: Sequence[str], residual: Callable[[ValveModel], np.ndarray], *,
                  columns: Sequence[int] | None = None, max_iter: int = 100) -> Solution:
    """Least-squares fit of the continuous parameters ``names`` of a copy of ``model``: the one fitting engine
    (``fit_params`` here, every fit of ``exact.workbench``).

    Args:
        model: Start values and structure (not modified; start values are clipped into the bounds).
        names: Continuous parameters to fit.
        residual: ``residual(m)`` -> (M, K) residuals of model ``m`` (e.g. one column per joint).
        columns: Per name the one residual column it affects (its joint): parameters of different columns are
            then perturbed together, so a Jacobian costs as many evaluations as one column has parameters.
            None: every parameter may affect every column (dense Jacobian, one evaluation per parameter).
        max_iter: Iteration limit of ``levenberg_marquardt``.

    Parameters are optimised relative to their start values (a zero start value as is), so gains of 1e-6 and
    time constants of 0.1 are equally well scaled; a result within 1e-9 (relative) of a bound is set onto it.
    """
    fitted = model.copy()
    names = list(names)
    lo, hi = fitted.param_bounds(names)
    x0 = np.clip(fitted.get_params(names), lo, hi)
    scale = np.where(np.abs(x0) > 1e-12, np.abs(x0), 1.0)
    if columns is None:
        groups = [[i] for i in range(len(names))]
    else:
        per_column: dict[int, list[int]] = {}
        for i, c in enumerate(columns):
            per_column.setdefault(c, []).append(i)
        depth = max((len(v) for v in per_column.values()), default=0)
        groups = [[v[k] for v in per_column.values() if k < len(v)] for k in range(depth)]
    cache: dict[str, np.ndarray] = {}
    rows: list[int] = []

    def fun(z: np.ndarray) -> np.ndarray:
        fitted.set_params(np.clip(z * scale, lo, hi), names)
        r = np.asarray(residual(fitted), dtype=float)
        r = r.reshape(len(r), -1)
        rows[:] = [len(r)]
        r = r.ravel(order='F')
        cache['z'], cache['f'] = z.copy(), r
        return r

    def jac(z: np.ndarray) -> np.ndarray:
        f0 = cache['f'] if 'z' in cache and np.array_equal(cache['z'], z) else fun(z)
        m = rows[0]
        jm = np.zeros((len(f0), len(z)))
        for g in groups:
            h = 1e-6 * np.maximum(np.abs(z[g]), 1.0)
            h = np.where(z[g] + h > hi[g] / scale[g], -h, h)
            z2 = z.copy()
            z2[g] += h
            f1 = fun(z2)
            for i, hi_ in zip(g, h):
                if columns is None:
                    jm[:, i] = (f1 - f0) / hi_
                else:
                    sl = slice(columns[i] * m, (columns[i] + 1) * m)
                    jm[sl, i] = (f1[sl] - f0[sl]) / hi_
        return jm

    z, nfev, cost, ok, msg = levenberg_marquardt(fun, jac, x0 / scale, lo / scale, hi / scale, max_iter)
    fitted.set_params(_snap(np.clip(z * scale, lo, hi), lo, hi), names)
    fitted.reset()
    return Solution(fitted, names, 0.5 * cost, nfev, ok, msg)


def _snap(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Values within 1e-9 (relative) of a bound set onto it."""
    tol = 1e-9 * np.maximum(1.0, np.abs(x))
    x = np.where(np.abs(x - lo) <= tol, lo, x)
    return np.where(np.abs(x - hi) <= tol, hi, x)


def levenberg_marquardt(fun: Callable[[np.ndarray], np.ndarray], jac: Callable[[np.ndarray], np.ndarray],
                        z0: np.ndarray, lo: np.ndarray, hi: np.ndarray, max_iter: int = 60, tol: float = 1e-10
                        ) -> tuple[np.ndarray, int, float, bool, str]:
    """Bounded Levenberg-Marquardt on 0.5 ||fun(z)||^2 with the normal equations (few parameters, many rows).

    Marquardt's diagonal scaling; parameters at a bound whose gradient points outwards are held there for
    the step (projected LM). Returns (z, residual evaluations, ||fun(z)||^2, converged, message); the
    evaluations of ``jac`` are not counted.
    """
    z = np.clip(np.asarray(z0, dtype=float), lo, hi)
    f = fun(z)
    cost = float(f @ f)
    lam = 1e-3
    nfev = 1
    for _ in range(max_iter):
        jm = jac(z)
        a = jm.T @ jm
        g = jm.T @ f
        active = ((z <= lo) & (g > 0)) | ((z >= hi) & (g < 0))
        free = ~active
        if not free.any() or np.max(np.abs(g[free])) <= 1e-14 * max(cost, 1e-300):
            return z, nfev, cost, True, 'gradient zero'
        af, gf = a[np.ix_(free, free)], g[free]
        diag = np.maximum(np.diag(af), 1e-12 * max(float(np.max(np.diag(af))), 1e-300))
        improved = False
        for _ in range(12):
            try:
                step = np.linalg.solve(af + lam * np.diag(diag), -gf)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            z_new = z.copy()
            z_new[free] += step
            z_new = np.clip(z_new, lo, hi)
            f_new = fun(z_new)
            nfev += 1
            c_new = float(f_new @ f_new)
            if c_new < cost:
                rel = (cost - c_new) / max(cost, 1e-300)
                moved = float(np.max(np.abs(z_new - z) / np.maximum(np.abs(z), 1e-8)))
                z, f, cost = z_new, f_new, c_new
                lam = max(lam * 0.3, 1e-9)
                improved = True
                if rel < tol or moved < tol:
                    return z, nfev, cost, True, 'converged'
                break
            lam *= 10.0
        if not improved:
            return z, nfev, cost, True, 'no further decrease'
    return z, nfev, cost, False, 'iteration limit'


# ---------------------------------------------------------------------------------------------------------
# fitting any parameters of a model to recordings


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
        nfev: Number of residual evaluations (without those of Jacobians).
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
               max_iter: int = 100) -> FitResult:
    """Least-squares fit of the selected continuous parameters on the one-step prediction error.

    Args:
        model: Start values and structure (not modified).
        which: Parameter names/patterns (``ValveModel.param_names``); None = every continuous parameter.
            Discrete parameters (whole control steps) cannot be fitted here: glob patterns skip them, naming one
            is an error; sweep them with ``sweep_param``. A delay is continuous: start it near the right whole
            step (``sweep_param``), its error has a local minimum per step.
        data: One or several recordings.
        max_iter: Iteration limit of the engine (``least_squares``).

    Returns:
        ``FitResult`` with the fitted copy. Parameters are optimised relative to their start values (a zero
        start value is optimised as is), so gains of 1e-6 and time constants of 0.1 are equally well scaled.
    """
    recs = _records(data)
    explicit = {which} if isinstance(which, str) else set(which or ())
    names = [n for n in model.param_names(which) if n in explicit or not model.param_spec(n).discrete]
    discrete = [n for n in names if model.param_spec(n).discrete]
    if discrete:
        raise ValueError(f'fit_params: {discrete} are discrete (whole control steps); sweep them with sweep_param')
    if not names:
        raise ValueError('fit_params: no parameters selected')
    sol = least_squares(model, names, lambda m: residuals(m, recs), max_iter=max_iter)
    return FitResult(model=sol.model, names=names, values=sol.model.get_params(names), cost=sol.cost,
                     rmse=rmse(sol.model, recs), success=sol.success, message=sol.message, nfev=sol.nfev)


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
