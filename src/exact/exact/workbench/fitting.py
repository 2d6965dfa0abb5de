"""Fitting a model structure to recordings, joint by joint, on the one-step (equation) error.

The error fitted is the one-step velocity error of ``ValveModel.predict_velocity`` driven by the recorded
valve commands at the measured positions, against the forward-difference velocity of the measured
positions (``exact.workbench.data``). It is fast (the model is evaluated vectorised over a whole recording)
and, because the commands are known exactly, unbiased by position noise.

How a structure is fitted (``fit_model``):

1. The base line: closed-form least squares of Eq. 1 per joint (``exact.hydraulics.fit_linear``).
2. Each effect in chain order, on the model built so far: its continuous parameters start from the best
   point of a coarse grid (``exact.workbench.candidates``; scored by the one-step error after an affine
   correction of each joint's prediction, which stands in for refitting the base), its discrete parameters
   (delays) are swept over their whole grid (the two best refined), then least squares refines it together
   with the base and the other effects of the same joints.
3. All continuous parameters together (``levenberg_marquardt``); each delay is re-checked one step either
   side.
4. Free-run polish: the continuous parameters once more on the integrated one-step error, the position
   error of the model's velocities integrated from the measured start of each segment (output error; for
   white position noise the maximum-likelihood criterion, while the one-step error of differenced positions
   is correlated noise). Free runs accumulate small velocity biases, so this is what makes them accurate;
   the one-step fit before it gives the start (and the F-tests of ``diagnose``).
5. A ``noise`` effect in the spec gets its std from the residual: differencing positions with white noise of
   std s gives a velocity residual whose lag-1 autocovariance is -s^2 / dt^2.

Joints are separable unless an effect couples them (flow sharing) or a global parameter is free: the
Jacobian is then dense, else block diagonal, and finite differences perturb one parameter of every joint at
once (as many model evaluations per Jacobian as one joint has parameters). Parameters given in the spec or
in a YAML are used as start values and skip the grid; ``fix`` holds parameters at their values.
"""

from __future__ import annotations

import copy
import fnmatch
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from exact.constants import JOINT_NAMES
from exact.hydraulics import FitData, ValveModel, fit_linear
from exact.workbench.candidates import Candidate, Context, candidate_for
from exact.workbench.data import Dataset, DataWarning, Segment
from exact.workbench.spec import ModelSpec, parse_spec

#: Default of the free-run polish (step 4).
POLISH = False


class FitError(ValueError):
    """A model cannot be fitted to these data (the message says why)."""


# ---------------------------------------------------------------------------------------------------------
# one-step data


class OneStep:
    """One-step data of some segments: per segment a ``FitData``, stacked targets, weights and variables.

    Attributes:
        records: One ``FitData`` per segment (valve[n], q[n], qdot[n] = (q[n+1] - q[n]) / dt).
        y: Measured velocities (M, 4) [rad/s], all segments stacked.
        w: Weights (M, 4): 0 where a sample is left out (near a joint limit), else 1.
        valve: Commands (M, 4) [counts]; q: positions (M, 4) [rad]; payload: (M,) or None.
        t: Session time (M,) [s] (since the earliest segment's start).
        starts: Start index of each segment in the stacked arrays (len(records) + 1 entries).
    """

    def __init__(self, ds: Dataset, segments: Sequence[Segment]) -> None:
        if not segments:
            raise FitError('no segments to fit or evaluate')
        self.dt = ds.dt
        self.segments = list(segments)
        self.records = []
        weights = []
        for s in segments:
            pl = None if s.payload is None else s.payload[:-1]
            self.records.append(FitData(s.valve[:-1], s.velocity(ds.dt), s.q[:-1], pl))
            weights.append((~ds.at_limit(s)).astype(float))
        self.y = np.concatenate([r.qdot for r in self.records])
        self.w = np.concatenate(weights)
        self.valve = np.concatenate([r.valve for r in self.records])
        self.q = np.concatenate([r.q for r in self.records])
        self.payload = None if any(r.payload is None for r in self.records) else \
            np.concatenate([r.payload for r in self.records])
        t_first = min(float(s.t[0]) for s in segments)
        self.t = np.concatenate([s.t[:-1] - t_first for s in segments])
        self.starts = np.cumsum([0] + [len(r.qdot) for r in self.records])
        self.n = len(self.y)

    def predict(self, model: ValveModel) -> np.ndarray:
        """One-step velocities (M, 4) [rad/s], each segment from the reset state."""
        out = [model.predict_velocity(r.valve, r.q, r.payload) for r in self.records]
        return np.concatenate(out) if len(out) > 1 else out[0]

    def residual(self, model: ValveModel) -> np.ndarray:
        """Measured minus predicted velocity (M, 4) [rad/s] (unweighted)."""
        return self.y - self.predict(model)

    def rss(self, model: ValveModel) -> np.ndarray:
        """Weighted residual sum of squares per joint (4,) [(rad/s)^2]."""
        return np.sum(self.w * self.residual(model) ** 2, axis=0)

    def integrated(self, r: np.ndarray, cols: Sequence[int]) -> np.ndarray:
        """Position errors [rad] from one-step residuals ``r`` (M, len(cols)) [rad/s] of joints ``cols``.

        ``out[n] = dt * sum(r[k..n])``: the error of q[n+1] when the model's velocities are integrated from the
        measured position at the start of the run k (a segment start, or the sample after one left out near a
        joint limit); the positions the model's effects depend on are the measured ones.
        """
        w = self.w[:, cols] > 0
        rr = np.where(w, r, 0.0) * self.dt
        out = np.empty_like(rr)
        idx_all = np.arange(self.n)
        for k in range(rr.shape[1]):
            reset = ~w[:, k]
            reset[self.starts[:-1]] = True
            c = np.cumsum(rr[:, k])
            anchor = np.maximum.accumulate(np.where(reset, idx_all, 0))
            out[:, k] = c - (c - rr[:, k])[anchor]
        return out

    def speed(self) -> np.ndarray:
        """99th percentile of |measured velocity| per joint (4,) [rad/s]."""
        return np.array([np.percentile(np.abs(self.y[self.w[:, j] > 0, j]), 99) if np.any(self.w[:, j] > 0)
                         else 0.0 for j in range(4)])

    def context(self) -> Context:
        return Context(speed=self.speed(), has_payload=self.payload is not None)


# ---------------------------------------------------------------------------------------------------------
# parameter bookkeeping


def joint_of(name: str) -> int | None:
    """Joint index of a per-joint parameter name ('dead_zone.boom.width' -> 1), None for a global one."""
    parts = name.split('.')
    return JOINT_NAMES.index(parts[1]) if len(parts) == 3 and parts[1] in JOINT_NAMES else None


def candidate_of(model: ValveModel, effect_name: str) -> Candidate:
    e = model.effect(effect_name)
    return candidate_for(type(e), e.plugin, e.plugin_file)


def free_names(model: ValveModel, joints: Sequence[str] = JOINT_NAMES, fix: Sequence[str] = (),
               free: Sequence[str] = ()) -> list[str]:
    """Continuous parameters of ``joints`` that fits may change: base and motion effects, minus each effect's
    identifiability-fixed parameters and ``fix`` patterns (``free`` patterns override both)."""
    names = []
    for key in model.param_names(None):
        eff, _, rest = key.partition('.')
        pname = rest.rpartition('.')[2]
        j = joint_of(key)
        if j is not None and JOINT_NAMES[j] not in joints:
            continue
        if eff != 'base':
            e = model.effect(eff)
            if e.stage == 'measurement':
                continue
            fixed = pname in candidate_of(model, eff).fixed
            if j is None and not set(e.joints) & set(joints):
                continue
        else:
            fixed = False
        if any(fnmatch.fnmatchcase(key, p) for p in fix):
            fixed = True
        if any(fnmatch.fnmatchcase(key, p) for p in free):
            fixed = False
        if not fixed:
            names.append(key)
    return names


def is_coupled(model: ValveModel, names: Sequence[str]) -> bool:
    """Whether the parameters ``names`` couple the joints (a global parameter or a coupled effect)."""
    for n in names:
        eff = n.partition('.')[0]
        if joint_of(n) is None:
            return True
        if eff != 'base' and candidate_of(model, eff).coupled:
            return True
    return False


def copy_joints(target: ValveModel, source: ValveModel, joints: Sequence[int]) -> None:
    """Copy every per-joint parameter of ``joints`` (continuous and discrete) from ``source`` into ``target``."""
    values = {k: v for k, v in source.params().items() if joint_of(k) in set(joints)}
    if values:
        target.set_params(values)


# ---------------------------------------------------------------------------------------------------------
# least squares


@dataclass
class Refined:
    """Result of ``refine``: the fitted copy, per-joint weighted RSS (4,) and the optimiser's report."""

    model: ValveModel
    rss: np.ndarray
    nfev: int = 0
    success: bool = True
    message: str = ''


def refine(model: ValveModel, names: Sequence[str], data: OneStep, max_nfev: int = 60,
           coupled: bool | None = None, integrate: bool = False) -> Refined:
    """Least-squares fit of the continuous parameters ``names``; ``model`` unchanged.

    The error is the one-step velocity error, or with ``integrate`` its running integral, the position error
    of velocities integrated from the measured start of each segment (``OneStep.integrated``: the free-run
    criterion, with position-dependent effects evaluated at the measured positions). ``Refined.rss`` is
    always the one-step RSS.
    """
    fitted = model.copy()
    names = list(names)
    if not names:
        return Refined(fitted, data.rss(fitted))
    coupled = is_coupled(fitted, names) if coupled is None else coupled
    x0 = fitted.get_params(names)
    lo, hi = fitted.param_bounds(names)
    x0 = np.clip(x0, lo, hi)
    scale = np.where(np.abs(x0) > 1e-12, np.abs(x0), 1.0)
    pj = [joint_of(n) for n in names]
    if coupled:
        rows = list(range(4))
    else:
        rows = sorted({j for j in pj if j is not None})
    sw = np.sqrt(data.w[:, rows])
    m = data.n
    block = {j: slice(i * m, (i + 1) * m) for i, j in enumerate(rows)}
    if coupled:
        groups = [[i] for i in range(len(names))]
    else:
        per_joint: dict[int, list[int]] = {}
        for i, j in enumerate(pj):
            per_joint.setdefault(j, []).append(i)
        depth = max(len(v) for v in per_joint.values())
        groups = [[v[k] for v in per_joint.values() if k < len(v)] for k in range(depth)]
    cache: dict[str, np.ndarray] = {}

    def fun(z: np.ndarray) -> np.ndarray:
        fitted.set_params(np.clip(z * scale, lo, hi), names)
        r = data.y[:, rows] - data.predict(fitted)[:, rows]
        r = (data.integrated(r, rows) if integrate else r * sw).ravel(order='F')
        cache['z'], cache['f'] = z.copy(), r
        return r

    def jac(z: np.ndarray) -> np.ndarray:
        f0 = cache['f'] if 'z' in cache and np.array_equal(cache['z'], z) else fun(z)
        jm = np.zeros((len(f0), len(z)))
        for g in groups:
            h = 1e-6 * np.maximum(np.abs(z[g]), 1.0)
            up = z[g] + h > hi[g] / scale[g]
            h = np.where(up, -h, h)
            z2 = z.copy()
            z2[g] += h
            f1 = fun(z2)
            for i, hi_ in zip(g, h):
                if coupled:
                    jm[:, i] = (f1 - f0) / hi_
                else:
                    sl = block[pj[i]]
                    jm[sl, i] = (f1[sl] - f0[sl]) / hi_
        return jm

    z, nfev, ok, msg = levenberg_marquardt(fun, jac, x0 / scale, lo / scale, hi / scale, max_nfev)
    fitted.set_params(_snap(np.clip(z * scale, lo, hi), lo, hi), names)
    fitted.reset()
    return Refined(fitted, data.rss(fitted), nfev, ok, msg)


def _snap(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Values within 1e-9 (relative) of a bound set onto it."""
    tol = 1e-9 * np.maximum(1.0, np.abs(x))
    x = np.where(np.abs(x - lo) <= tol, lo, x)
    return np.where(np.abs(x - hi) <= tol, hi, x)


def levenberg_marquardt(fun, jac, z0: np.ndarray, lo: np.ndarray, hi: np.ndarray, max_iter: int = 60,
                        tol: float = 1e-10) -> tuple[np.ndarray, int, bool, str]:
    """Bounded Levenberg-Marquardt on 0.5 ||fun(z)||^2 with the normal equations (few parameters, many rows).

    Marquardt's diagonal scaling; parameters at a bound whose gradient points outwards are held there for
    the step (projected LM). Returns (z, function evaluations, converged, message).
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
            return z, nfev, True, 'gradient zero'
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
                    return z, nfev, True, 'converged'
                break
            lam *= 10.0
        if not improved:
            return z, nfev, True, 'no further decrease'
    return z, nfev, False, 'iteration limit'


def affine_rss(y: np.ndarray, p: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per-joint weighted RSS of y after the best affine map of p (y ~ s * p + c): (4,)."""
    sw = np.maximum(w.sum(axis=0), 1e-300)
    my = (w * y).sum(axis=0) / sw
    mp = (w * p).sum(axis=0) / sw
    yc, pc = y - my, p - mp
    syy = (w * yc * yc).sum(axis=0)
    spp = (w * pc * pc).sum(axis=0)
    syp = (w * yc * pc).sum(axis=0)
    return np.where(spp > 1e-300, syy - syp ** 2 / np.maximum(spp, 1e-300), syy)


def scan(model: ValveModel, points: Sequence[dict[str, float]], data: OneStep) -> np.ndarray:
    """Affine-corrected one-step RSS (P, 4) of ``model`` with each point's parameter values set."""
    work = model.copy()
    out = np.empty((len(points), 4))
    for i, pt in enumerate(points):
        work.set_params(pt)
        out[i] = affine_rss(data.y, data.predict(work), data.w)
    return out


# ---------------------------------------------------------------------------------------------------------
# one effect


def init_effect(model: ValveModel, effect_name: str, data: OneStep, ctx: Context, given: set[str] = frozenset(),
                fix: Sequence[str] = (), free: Sequence[str] = (), max_nfev: int = 60) -> Refined:
    """Start values and fit of one effect already in ``model`` (see the module docstring, step 2).

    Parameters named in ``given`` keep their values as start (no grid); the base and the other effects of
    the effect's joints are refined with it.
    """
    e = model.effect(effect_name)
    cand = candidate_of(model, effect_name)
    joints = [JOINT_NAMES.index(j) for j in e.joints]
    coupled = cand.coupled
    work = model.copy()
    specs = {p.name: p for p in type(e).params}

    def pname(p: str, j: int | None) -> str:
        return f'{e.name}.{JOINT_NAMES[j]}.{p}' if j is not None else f'{e.name}.{p}'

    def allowed(n: str) -> bool:
        if any(fnmatch.fnmatchcase(n, p) for p in free):
            return True
        return not any(fnmatch.fnmatchcase(n, p) for p in fix)

    # 1. grid for continuous parameters without given values
    todo = {p: [j for j in (joints if specs[p].per_joint else [None])
                if pname(p, j) not in given and allowed(pname(p, j))] for p in cand.continuous if p in specs}
    todo = {p: js for p, js in todo.items() if js}
    if todo:
        points = []
        for pt in cand.grid(ctx):
            vals = {}
            for p, js in todo.items():
                if p not in pt:
                    continue
                lo, hi = specs[p].lower, specs[p].upper
                for j in js:
                    v = float(pt[p][0 if j is None else j])
                    vals[pname(p, j)] = min(max(v, lo), hi)
            points.append(vals)
        points = [pt for pt in points if pt]
        if points and coupled:
            # an effect that only acts in combination (flow sharing) is invisible to the scan from most
            # starts: refine its own parameters from every start and keep the best
            own = sorted({k for pt in points for k in pt})
            best_r: Refined | None = None
            for pt in points:
                trial = work.copy()
                trial.set_params(pt)
                r = refine(trial, own, data, max_nfev=30, coupled=True)
                if best_r is None or r.rss[joints].sum() < best_r.rss[joints].sum():
                    best_r = r
            work = best_r.model
        elif points:
            rss = scan(work, points, data)
            if any(j is None for js in todo.values() for j in js):
                best = int(np.argmin(rss[:, joints].sum(axis=1)))
                work.set_params(points[best])
            else:
                for j in joints:
                    best = int(np.argmin(rss[:, j]))
                    work.set_params({k: v for k, v in points[best].items() if joint_of(k) == j})

    names = free_names(work, e.joints, fix, free)
    if coupled:
        names = free_names(work, JOINT_NAMES, fix, free)
    # 2. discrete parameters (whole grid, two best refined)
    for p in cand.discrete:
        keys = [pname(p, j) for j in joints if pname(p, j) not in given and allowed(pname(p, j))]
        if not keys:
            continue
        grid = work.param_grid(keys[0])
        rss = scan(work, [{k: float(v) for k in keys} for v in grid], data)
        tried: list[Refined] = []
        order = np.argsort(rss, axis=0)
        for rank in range(min(2, len(grid))):
            trial = work.copy()
            trial.set_params({k: float(grid[order[rank, joint_of(k)]]) for k in keys})
            tried.append(refine(trial, names, data, max_nfev, coupled or None))
        best = tried[0]
        for other in tried[1:]:
            better = [j for j in joints if other.rss[j] < best.rss[j]]
            if better and not coupled:
                copy_joints(best.model, other.model, better)
                best.rss[better] = other.rss[better]
            elif coupled and other.rss[joints].sum() < best.rss[joints].sum():
                best = other
        work = best.model
    return refine(work, names, data, max_nfev, coupled or None)


# ---------------------------------------------------------------------------------------------------------
# a whole structure


@dataclass
class FitOutcome:
    """A fitted model and how the fit went.

    Attributes:
        spec: The spec text.
        model: The fitted model (the YAML ``fit`` writes).
        rmse: One-step RMS error on the fit set per joint (4,) [rad/s].
        names: The fitted continuous parameters.
        notes: Remarks (parameters at a bound, noise estimates).
        seconds: Time the fit took [s].
        fitted: False when the spec was used as given (a plant or model YAML).
    """

    spec: str
    model: ValveModel
    rmse: np.ndarray
    names: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0
    fitted: bool = True


def _check_model_data(model: ValveModel, ds: Dataset, fitting: bool) -> list[str]:
    """Errors for a model the data cannot fit; notes (also warned) for one used as given."""
    if abs(model.dt - ds.dt) > 1e-12:
        raise FitError(f'model dt = {model.dt} s differs from the data grid dt = {ds.dt} s (load the data with '
                       f'dt={model.dt} or use a model with dt={ds.dt})')
    users = [e.name for e in model.effects if type(e).type_name == 'payload' or
             (e.plugin is not None and getattr(type(e), 'fit_needs_payload', False))]
    if users and not ds.has_payload:
        if fitting:
            raise FitError(f'effects {users} need a payload measure, but the bags carry none (give --payload-topic '
                           f'/ LoadOptions.payload_topic)')
        note = f'{model.name}: the bags carry no payload measure: effects {users} evaluated with payload 0'
        warnings.warn(note, DataWarning, stacklevel=3)
        return [note]
    return []


def noise_std(model: ValveModel, data: OneStep) -> np.ndarray:
    """Position-noise std per joint (4,) [rad] from the lag-1 autocovariance of the one-step residual."""
    r = data.residual(model) * (data.w > 0)
    c1 = np.zeros(4)
    n = np.zeros(4)
    for a, b in zip(data.starts[:-1], data.starts[1:]):
        c1 += np.sum(r[a:b - 1] * r[a + 1:b], axis=0)
        n += np.sum((data.w[a:b - 1] > 0) & (data.w[a + 1:b] > 0), axis=0)
    gamma = c1 / np.maximum(n, 1)
    return data.dt * np.sqrt(np.maximum(-gamma, 0.0))


def fit_model(spec: str | ModelSpec | ValveModel, ds: Dataset, fix: Sequence[str] = (), free: Sequence[str] = (),
              refit: bool = True, data: OneStep | None = None, polish: bool = POLISH) -> FitOutcome:
    """Fit a model structure on the fit episodes of ``ds``.

    Args:
        spec: Model spec text (``exact.workbench.spec``), a parsed ``ModelSpec`` or a ``ValveModel``.
        ds: The data (fit episodes are used).
        fix: Parameter names/patterns held at their values ('delay.*', 'base.swing.*').
        free: Patterns fitted even if the effect holds them fixed for identifiability.
        refit: False: a spec that is exactly a plant/YAML (or a ValveModel) is returned as it is.
        data: Precomputed one-step data of the fit set (saves time when fitting many specs).
        polish: Step 4 (free-run polish) on or off.

    Returns:
        ``FitOutcome`` with the fitted copy.
    """
    t_start = time.perf_counter()
    ms = spec if isinstance(spec, ModelSpec) else parse_spec(spec, ds.dt)
    as_given = ms.fixed and not refit
    given_notes = _check_model_data(ms.model, ds, fitting=not as_given)
    data = data if data is not None else OneStep(ds, ds.fit)
    if as_given:
        m = ms.model.copy()
        return FitOutcome(ms.text, m, np.sqrt(data.rss(m) / np.maximum(data.w.sum(0), 1)), [], given_notes,
                          time.perf_counter() - t_start, fitted=False)
    given = set(ms.given)
    src = ms.model.copy()
    ctx = data.context()
    base = copy.deepcopy(src.base)
    work = ValveModel(base, [], dt=src.dt, name=src.name, description=src.description, payload_unit=src.payload_unit)
    base_keys = [f'base.{j}.{p}' for j in JOINT_NAMES for p in ('a', 'b')]
    if not all(k in given for k in base_keys):
        mask = data.w > 0
        a, b = fit_linear(data.valve, data.y, unit=base.options.unit, step_s=base.options.step_s, mask=mask)
        vals = {f'base.{j}.a': a[i] for i, j in enumerate(JOINT_NAMES)}
        vals.update({f'base.{j}.b': b[i] for i, j in enumerate(JOINT_NAMES)})
        vals = {k: v for k, v in vals.items() if not any(fnmatch.fnmatchcase(k, p) for p in fix)}
        work.set_params(vals)
    motion = [e for e in src.effects if e.stage != 'measurement']
    measurement = [e for e in src.effects if e.stage == 'measurement']
    for e in motion:
        work = ValveModel(copy.deepcopy(work.base), [copy.deepcopy(x) for x in (*work.effects, e)], dt=src.dt,
                          name=src.name, description=src.description, payload_unit=src.payload_unit)
        work = init_effect(work, e.name, data, ctx, given, fix, free).model
    names = free_names(work, JOINT_NAMES, fix, free)
    result = refine(work, names, data, max_nfev=100)
    work = result.model
    # delays: one step either side
    discrete: list[str] = []
    for key in work.params():
        eff = key.partition('.')[0]
        if eff == 'base' or key in given or any(fnmatch.fnmatchcase(key, p) for p in fix):
            continue
        if work.param_spec(key).discrete:
            discrete.append(key)
    if discrete:
        for step in (-1, 1):
            trial = work.copy()
            vals = {}
            for k in discrete:
                v = trial.params()[k] + step * trial.dt
                spec_k = trial.param_spec(k)
                if spec_k.lower - 1e-9 <= v <= spec_k.upper + 1e-9:
                    vals[k] = round(v / trial.dt) * trial.dt
            if not vals:
                continue
            trial.set_params(vals)
            tr = refine(trial, names, data, max_nfev=60)
            better = [j for j in range(4) if tr.rss[j] < result.rss[j] * (1 - 1e-9)]
            if better and not is_coupled(work, names):
                copy_joints(work, tr.model, better)
                result = Refined(work, data.rss(work))
            elif better and tr.rss.sum() < result.rss.sum():
                work, result = tr.model, tr
    if polish:  # the same parameters on the integrated (position) error, what free runs are scored on
        work = refine(work, names, data, max_nfev=40, integrate=True).model
    notes = []
    lo, hi = work.param_bounds(names)
    for n, v, a, b in zip(names, work.get_params(names), lo, hi):
        if (np.isfinite(a) and abs(v - a) <= 1e-9 * max(1.0, abs(a))) or \
                (np.isfinite(b) and abs(v - b) <= 1e-9 * max(1.0, abs(b))):
            notes.append(f'{n} = {v:.6g} ended at a bound of [{a:g}, {b:g}]')
    final_effects = [copy.deepcopy(x) for x in work.effects] + [copy.deepcopy(x) for x in measurement]
    final = ValveModel(copy.deepcopy(work.base), final_effects, dt=src.dt, name=src.name,
                       description=src.description or f'fitted by exact model fit: {ms.text}',
                       payload_unit=src.payload_unit)
    for e in measurement:
        if type(e).type_name == 'noise':
            std = noise_std(final, data)
            vals = {f'{e.name}.{j}.std': float(std[JOINT_NAMES.index(j)]) for j in e.joints
                    if f'{e.name}.{j}.std' not in given}
            final.set_params(vals)
            if vals:
                notes.append('noise std from the residual: ' + ', '.join(f'{k.split(".")[1]} {v * 1e3:.2f} mrad'
                                                                         for k, v in vals.items()))
    final.reset()
    rmse = np.sqrt(data.rss(final) / np.maximum(data.w.sum(0), 1))
    return FitOutcome(ms.text, final, rmse, names, notes, time.perf_counter() - t_start)
