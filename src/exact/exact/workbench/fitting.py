"""Fitting a model structure to recordings, joint by joint, on the one-step (equation) error.

The error fitted is the one-step velocity error of ``ValveModel.predict_velocity`` driven by the recorded
valve commands at the measured positions, against the forward-difference velocity of the measured
positions (``exact.workbench.data.SegmentSet``, the data every fit and score takes). It is fast (the model
is evaluated vectorised over a whole recording) and, because the commands are known exactly, unbiased by
position noise.

How a structure is fitted (``fit_model``):

1. The base line: closed-form least squares of Eq. 1 per joint (``exact.hydraulics.fit_linear``).
2. Each effect in chain order, on the model built so far: its continuous parameters start from the best
   point of a coarse grid (``exact.workbench.candidates``; scored by the one-step error after an affine
   correction of each joint's prediction, which stands in for refitting the base), its discrete parameters
   (delays) are swept over their whole grid (the two best refined), then least squares refines it together
   with the base and the other effects of the same joints.
3. All continuous parameters together; each delay is re-checked one step either side (then refined again: a
   delay is continuous, interpolated between control steps) and goes back to the nearest whole step where the
   data cannot tell the difference (F-test, ``_whole_steps``).
4. Free-run polish: the continuous parameters once more on the integrated one-step error, the position
   error of the model's velocities integrated from the measured start of each segment (output error; for
   white position noise the maximum-likelihood criterion, while the one-step error of differenced positions
   is correlated noise). Free runs accumulate small velocity biases, so this is what makes them accurate;
   the one-step fit before it gives the start (and the F-tests of ``diagnose``).
5. A ``noise`` effect in the spec gets its std from the residual: differencing positions with white noise of
   std s gives a velocity residual whose lag-1 autocovariance is -s^2 / dt^2.

Every least-squares step runs on the one fitting engine, ``exact.hydraulics.fit.least_squares`` (bounded
Levenberg-Marquardt). Joints are separable unless an effect couples them (flow sharing) or a global parameter
is free: the Jacobian is then dense, else block diagonal, and finite differences perturb one parameter of
every joint at once (as many model evaluations per Jacobian as one joint has parameters). Parameters given
in the spec or in a YAML are used as start values and skip the grid; ``fix`` holds parameters at their
values.
"""

from __future__ import annotations

import copy
import fnmatch
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from exact.constants import JOINT_NAMES
from exact.hydraulics import ValveModel, fit_linear
from exact.hydraulics.fit import least_squares
from exact.workbench.candidates import Candidate, Context, candidate_for
from exact.workbench.data import Dataset, DataWarning, SegmentSet, as_view
from exact.workbench.spec import ModelSpec, parse_spec

#: Default of the free-run polish (step 4).
POLISH = False


class FitError(ValueError):
    """A model cannot be fitted to these data (the message says why)."""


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


def refine(model: ValveModel, names: Sequence[str], data: SegmentSet, max_nfev: int = 60,
           coupled: bool | None = None, integrate: bool = False) -> Refined:
    """Least-squares fit of the continuous parameters ``names`` (``exact.hydraulics.fit.least_squares``, at most
    ``max_nfev`` iterations); ``model`` unchanged.

    The error is the one-step velocity error, or with ``integrate`` its running integral, the position error
    of velocities integrated from the measured start of each segment (``SegmentSet.integrated``: the free-run
    criterion, with position-dependent effects evaluated at the measured positions). Uncoupled parameters
    give a block-diagonal Jacobian (one block per joint). ``Refined.rss`` is always the one-step RSS.
    """
    names = list(names)
    if not names:
        return Refined(model.copy(), data.rss(model))
    coupled = is_coupled(model, names) if coupled is None else coupled
    pj = [joint_of(n) for n in names]
    rows = list(range(4)) if coupled else sorted({j for j in pj if j is not None})
    sw = np.sqrt(data.w[:, rows])

    def residual(m: ValveModel) -> np.ndarray:
        r = data.y[:, rows] - data.predict(m)[:, rows]
        return data.integrated(r, rows) if integrate else r * sw

    sol = least_squares(model, names, residual, columns=None if coupled else [rows.index(j) for j in pj],
                        max_iter=max_nfev)
    return Refined(sol.model, data.rss(sol.model), sol.nfev, sol.success, sol.message)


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


def scan(model: ValveModel, points: Sequence[dict[str, float]], data: SegmentSet) -> np.ndarray:
    """Affine-corrected one-step RSS (P, 4) of ``model`` with each point's parameter values set."""
    work = model.copy()
    out = np.empty((len(points), 4))
    for i, pt in enumerate(points):
        work.set_params(pt)
        out[i] = affine_rss(data.y, data.predict(work), data.w)
    return out


# ---------------------------------------------------------------------------------------------------------
# one effect


@dataclass
class _EffectKeys:
    """The parameter keys of one effect being fitted and which of them a fit may set (``init_effect``)."""

    name: str
    joints: list[int]
    given: set[str]
    fix: Sequence[str]
    free: Sequence[str]

    def key(self, p: str, j: int | None) -> str:
        return f'{self.name}.{JOINT_NAMES[j]}.{p}' if j is not None else f'{self.name}.{p}'

    def settable(self, key: str) -> bool:
        """Not given, and not fixed (unless a ``free`` pattern frees it)."""
        if key in self.given:
            return False
        if any(fnmatch.fnmatchcase(key, p) for p in self.free):
            return True
        return not any(fnmatch.fnmatchcase(key, p) for p in self.fix)


def _grid_start(work: ValveModel, cand: Candidate, keys: _EffectKeys, data: SegmentSet, ctx: Context
                ) -> ValveModel:
    """Step 2's start: the best point of the candidate's grid for the continuous parameters without given
    values (per joint, or over the joints for a global parameter); a coupled effect, invisible to the scan
    from most starts, is refined from every point instead."""
    specs = {p.name: p for p in cand.cls.params}
    todo = {p: [j for j in (keys.joints if specs[p].per_joint else [None]) if keys.settable(keys.key(p, j))]
            for p in cand.continuous if p in specs}
    todo = {p: js for p, js in todo.items() if js}
    points = []
    for pt in cand.grid(ctx) if todo else ():
        vals = {keys.key(p, j): min(max(float(pt[p][0 if j is None else j]), specs[p].lower), specs[p].upper)
                for p, js in todo.items() if p in pt for j in js}
        if vals:
            points.append(vals)
    if not points:
        return work
    if cand.coupled:  # flow sharing: refine its own parameters from every start and keep the best
        own = sorted({k for pt in points for k in pt})
        best: Refined | None = None
        for pt in points:
            trial = work.copy()
            trial.set_params(pt)
            r = refine(trial, own, data, max_nfev=30, coupled=True)
            if best is None or r.rss[keys.joints].sum() < best.rss[keys.joints].sum():
                best = r
        return best.model
    rss = scan(work, points, data)
    if any(j is None for js in todo.values() for j in js):
        work.set_params(points[int(np.argmin(rss[:, keys.joints].sum(axis=1)))])
    else:
        for j in keys.joints:
            work.set_params({k: v for k, v in points[int(np.argmin(rss[:, j]))].items() if joint_of(k) == j})
    return work


def _sweep_discrete(work: ValveModel, cand: Candidate, keys: _EffectKeys, names: list[str], data: SegmentSet,
                    max_nfev: int) -> ValveModel:
    """Step 2's discrete parameters (delays): each over its whole grid, the two best refined, the better kept
    per joint (a coupled effect: over all its joints)."""
    for p in cand.discrete:
        ks = [keys.key(p, j) for j in keys.joints if keys.settable(keys.key(p, j))]
        if not ks:
            continue
        grid = work.param_grid(ks[0])
        order = np.argsort(scan(work, [{k: float(v) for k in ks} for v in grid], data), axis=0)
        tried: list[Refined] = []
        for rank in range(min(2, len(grid))):
            trial = work.copy()
            trial.set_params({k: float(grid[order[rank, joint_of(k)]]) for k in ks})
            tried.append(refine(trial, names, data, max_nfev, cand.coupled or None))
        best = tried[0]
        for other in tried[1:]:
            better = [j for j in keys.joints if other.rss[j] < best.rss[j]]
            if better and not cand.coupled:
                copy_joints(best.model, other.model, better)
                best.rss[better] = other.rss[better]
            elif cand.coupled and other.rss[keys.joints].sum() < best.rss[keys.joints].sum():
                best = other
        work = best.model
    return work


def init_effect(model: ValveModel, effect_name: str, data: SegmentSet, ctx: Context, given: set[str] = frozenset(),
                fix: Sequence[str] = (), free: Sequence[str] = (), max_nfev: int = 60) -> Refined:
    """Start values and fit of one effect already in ``model`` (see the module docstring, step 2).

    Parameters named in ``given`` keep their values as start (no grid); the base and the other effects of
    the effect's joints (of all joints for a coupled effect) are refined with it.
    """
    e = model.effect(effect_name)
    cand = candidate_of(model, effect_name)
    keys = _EffectKeys(e.name, [JOINT_NAMES.index(j) for j in e.joints], set(given), fix, free)
    work = _grid_start(model.copy(), cand, keys, data, ctx)
    names = free_names(work, JOINT_NAMES if cand.coupled else e.joints, fix, free)
    work = _sweep_discrete(work, cand, keys, names, data, max_nfev)
    return refine(work, names, data, max_nfev, cand.coupled or None)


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


def _check_model_data(model: ValveModel, data: SegmentSet, fitting: bool) -> tuple[list[str], list[str]]:
    """(notes, parameter patterns to hold) for a model whose effects read signals the data do not carry.

    Fitting: an effect needing the payload, or a signal without a neutral default, is a ``FitError``; one with a
    neutral default (the oil temperature's reference) is evaluated there and its parameters are held (they are
    not identifiable without the signal). Used as given: a note (also warned) for each.
    """
    if abs(model.dt - data.dt) > 1e-12:
        raise FitError(f'model dt = {model.dt} s differs from the data grid dt = {data.dt} s (load the data with '
                       f'dt={model.dt} or use a model with dt={data.dt})')
    users = [e.name for e in model.effects if type(e).type_name == 'payload' or
             (e.plugin is not None and getattr(type(e), 'fit_needs_payload', False))]
    notes, hold = [], []
    if users and not data.has_payload:
        if fitting:
            raise FitError(f'effects {users} need a payload measure, but the bags carry none (give --payload-topic '
                           f'/ LoadOptions.payload_topic)')
        notes.append(f'{model.name}: the bags carry no payload measure: effects {users} evaluated with payload 0')
    for e in model.effects:
        missing = [n for n in type(e).inputs if n not in data.signals and n != 'payload']
        if not missing:
            continue
        neutral = all(e.signal_default(n) is not None for n in missing)
        if fitting and not neutral:
            raise FitError(f'effect {e.name!r} needs the signal(s) {missing}, but the bags carry none (give --signal '
                           f'{missing[0]}=TOPIC[:FIELD] / LoadOptions.signals)')
        notes.append(f'{model.name}: the bags carry no {", ".join(missing)} signal: effect {e.name!r} evaluated at '
                     f'its neutral value ({", ".join(f"{n} = {e.signal_default(n):g}" for n in missing)})'
                     + (', its parameters held' if fitting else ''))
        hold.append(f'{e.name}.*')
    for note in notes:
        warnings.warn(note, DataWarning, stacklevel=3)
    return notes, hold


def noise_std(model: ValveModel, data: SegmentSet) -> np.ndarray:
    """Position-noise std per joint (4,) [rad] from the lag-1 autocovariance of the one-step residual."""
    r = data.residual(model) * (data.w > 0)
    c1 = np.zeros(4)
    n = np.zeros(4)
    for a, b in zip(data.starts[:-1], data.starts[1:]):
        c1 += np.sum(r[a:b - 1] * r[a + 1:b], axis=0)
        n += np.sum((data.w[a:b - 1] > 0) & (data.w[a + 1:b] > 0), axis=0)
    gamma = c1 / np.maximum(n, 1)
    return data.dt * np.sqrt(np.maximum(-gamma, 0.0))


def context(data: SegmentSet) -> Context:
    """What the candidates' start grids scale with: the measured speeds and whether there is a payload."""
    return Context(speed=data.speed(), has_payload=data.payload is not None, signals=tuple(data.signals))


def one_step_rmse(model: ValveModel, data: SegmentSet) -> np.ndarray:
    """Weighted one-step RMS error per joint (4,) [rad/s]."""
    return np.sqrt(data.rss(model) / np.maximum(data.w.sum(0), 1))


def _rebuilt(src: ValveModel, base, effects, description: str | None = None) -> ValveModel:
    """A model with ``src``'s identity (dt, name, payload unit) on copies of ``base`` and ``effects``."""
    return ValveModel(copy.deepcopy(base), [copy.deepcopy(x) for x in effects], dt=src.dt, name=src.name,
                      description=src.description if description is None else description,
                      payload_unit=src.payload_unit)


def _base_line(src: ValveModel, data: SegmentSet, given: set[str], fix: Sequence[str]) -> ValveModel:
    """Step 1: the base of ``src`` alone, its Eq. 1 line fitted in closed form (given and fixed values kept)."""
    work = _rebuilt(src, src.base, [])
    if all(f'base.{j}.{p}' in given for j in JOINT_NAMES for p in ('a', 'b')):
        return work
    opts = work.base.options
    a, b = fit_linear(data.valve, data.y, unit=opts.unit, step_s=opts.step_s, mask=data.w > 0)
    vals = {f'base.{j}.a': a[i] for i, j in enumerate(JOINT_NAMES)}
    vals.update({f'base.{j}.b': b[i] for i, j in enumerate(JOINT_NAMES)})
    work.set_params({k: v for k, v in vals.items() if not any(fnmatch.fnmatchcase(k, p) for p in fix)})
    return work


def _delay_neighbours(work: ValveModel, result: Refined, names: list[str], data: SegmentSet, given: set[str],
                      fix: Sequence[str]) -> ValveModel:
    """Step 3's delay check: every fitted delay one step either side, kept per joint where it fits better.

    Each shift is tried twice: the other parameters refined from where they are, and with the joint's spool lag
    moved the other way by the same time (``_lag_traded``). A pure delay and a first-order lag look alike in
    the one-step error (delay + tau is the response's effective delay), so a delay fitted before the lag can
    absorb it and leave the lag at its bound of 0, a local minimum that refining from there does not leave
    (seen on a boom: 0.26 s with no lag for the machine's 0.2 s with tau 0.15 s).
    """
    discrete = _swept(work, given, fix)
    for step in (-1, 1) if discrete else ():
        trial = work.copy()
        vals = {}
        for k in discrete:
            v = trial.params()[k] + step * trial.dt
            spec_k = trial.param_spec(k)
            if spec_k.lower - 1e-9 <= v <= spec_k.upper + 1e-9:
                vals[k] = round(v / trial.dt) * trial.dt if spec_k.discrete else min(max(v, spec_k.lower),
                                                                                       spec_k.upper)
        if not vals:
            continue
        trial.set_params(vals)
        for start in (trial, _lag_traded(trial, work, vals, names)):
            if start is None:
                continue
            tr = refine(start, names, data, max_nfev=60)
            better = [j for j in range(4) if tr.rss[j] < result.rss[j] * (1 - 1e-9)]
            if better and not is_coupled(work, names):
                copy_joints(work, tr.model, better)
                result = Refined(work, data.rss(work))
            elif better and tr.rss.sum() < result.rss.sum():
                work, result = tr.model, tr
    return work


def _lag_traded(trial: ValveModel, work: ValveModel, shifted: dict[str, float], names: list[str]
                ) -> ValveModel | None:
    """``trial`` (delays shifted) with each shifted joint's free lag time constants moved by minus the shift
    (within their bounds), or None where no joint has a free lag."""
    params = trial.params()
    before = work.params()
    trade = {}
    for k, v in shifted.items():
        joint = k.split('.')[1] if k.count('.') == 2 else None
        for lag in [n for n in names if joint and n.endswith(f'.{joint}.tau_s') and n.startswith('lag')]:
            spec_l = trial.param_spec(lag)
            trade[lag] = min(max(params[lag] - (v - before[k]), spec_l.lower), spec_l.upper)
    trade = {k: v for k, v in trade.items() if abs(v - params[k]) > 1e-12}
    if not trade:
        return None
    out = trial.copy()
    out.set_params(trade)
    return out


def _swept(work: ValveModel, given: set[str], fix: Sequence[str]) -> list[str]:
    """The discrete and swept parameters (delays) of the effects a fit may change."""
    return [k for k in work.params() if k.partition('.')[0] != 'base' and k not in given
            and not any(fnmatch.fnmatchcase(k, p) for p in fix)
            and (work.param_spec(k).discrete or work.param_spec(k).sweep)]


def _whole_steps(work: ValveModel, names: list[str], data: SegmentSet, given: set[str], fix: Sequence[str],
                 p_max: float = 1e-3) -> ValveModel:
    """Step 3's last check: a fitted swept parameter (a delay) off the control-step grid goes back to the nearest
    whole step where the data cannot tell the two apart (the one-step RSS grows by less than an F-test at
    ``p_max`` allows for one parameter, the others refitted): a delay of 0.3 s fitted as 0.2996 s stays 0.3 s,
    one of 0.35 s stays 0.35 s."""
    swept = [k for k in _swept(work, given, fix) if work.param_spec(k).sweep and k in names]
    params = work.params()
    off = {k: round(params[k] / work.dt) * work.dt for k in swept
           if abs(params[k] / work.dt - round(params[k] / work.dt)) > 1e-9}
    if not off:
        return work
    trial = work.copy()
    trial.set_params(off)
    rest = [n for n in names if n not in off]
    snapped = refine(trial, rest, data, max_nfev=60)
    before = data.rss(work)
    n_fit = data.w.sum(axis=0)
    crit = stats.f.isf(p_max, 1, np.maximum(n_fit - len(names) / 4 - 1, 1))
    ok = (snapped.rss - before) / np.maximum(before / np.maximum(n_fit - len(names) / 4 - 1, 1), 1e-300) < crit
    joints = [j for j in range(4) if ok[j] and any(joint_of(k) == j for k in off)]
    if not joints:
        return work
    if is_coupled(work, names):
        return snapped.model if all(ok[joint_of(k)] for k in off) else work
    copy_joints(work, snapped.model, joints)
    return work


def _bound_notes(model: ValveModel, names: list[str]) -> list[str]:
    """A note for every fitted parameter that ended at one of its bounds."""
    notes = []
    lo, hi = model.param_bounds(names)
    for n, v, a, b in zip(names, model.get_params(names), lo, hi):
        if (np.isfinite(a) and abs(v - a) <= 1e-9 * max(1.0, abs(a))) or \
                (np.isfinite(b) and abs(v - b) <= 1e-9 * max(1.0, abs(b))):
            notes.append(f'{n} = {v:.6g} ended at a bound of [{a:g}, {b:g}]')
    return notes


def _measurement_effects(final: ValveModel, data: SegmentSet, given: set[str]) -> list[str]:
    """Step 5: the std of a ``noise`` effect from the residual (given values kept); returns the notes."""
    notes = []
    for e in final.effects:
        if e.stage != 'measurement' or type(e).type_name != 'noise':
            continue
        std = noise_std(final, data)
        vals = {f'{e.name}.{j}.std': float(std[JOINT_NAMES.index(j)]) for j in e.joints
                if f'{e.name}.{j}.std' not in given}
        final.set_params(vals)
        if vals:
            notes.append('noise std from the residual: ' + ', '.join(f'{k.split(".")[1]} {v * 1e3:.2f} mrad'
                                                                     for k, v in vals.items()))
    return notes


def fit_model(spec: str | ModelSpec | ValveModel, data: Dataset | SegmentSet, fix: Sequence[str] = (),
              free: Sequence[str] = (), refit: bool = True, polish: bool = POLISH) -> FitOutcome:
    """Fit a model structure (the steps of the module docstring).

    Args:
        spec: Model spec text (``exact.workbench.spec``), a parsed ``ModelSpec`` or a ``ValveModel``.
        data: The segments to fit: a ``SegmentSet``, or a ``Dataset`` (its fit episodes, ``Dataset.view('fit')``).
        fix: Parameter names/patterns held at their values ('delay.*', 'base.swing.*').
        free: Patterns fitted even if the effect holds them fixed for identifiability.
        refit: False: a spec that is exactly a plant/YAML (or a ValveModel) is returned as it is.
        polish: Step 4 (free-run polish) on or off.

    Returns:
        ``FitOutcome`` with the fitted copy.
    """
    t_start = time.perf_counter()
    data = as_view(data, 'fit')
    ms = spec if isinstance(spec, ModelSpec) else parse_spec(spec, data.dt)
    as_given = ms.fixed and not refit
    given_notes, held = _check_model_data(ms.model, data, fitting=not as_given)
    fix = [*fix, *held]
    if as_given:
        m = ms.model.copy()
        return FitOutcome(ms.text, m, one_step_rmse(m, data), [], given_notes, time.perf_counter() - t_start,
                          fitted=False)
    given = set(ms.given)
    src = ms.model.copy()
    ctx = context(data)
    work = _base_line(src, data, given, fix)
    for e in [e for e in src.effects if e.stage != 'measurement']:
        work = _rebuilt(src, work.base, (*work.effects, e))
        work = init_effect(work, e.name, data, ctx, given, fix, free).model
    names = free_names(work, JOINT_NAMES, fix, free)
    result = refine(work, names, data, max_nfev=100)
    work = _delay_neighbours(result.model, result, names, data, given, fix)
    work = _whole_steps(work, names, data, given, fix)
    if polish:  # the same parameters on the integrated (position) error, what free runs are scored on
        work = refine(work, names, data, max_nfev=40, integrate=True).model
    notes = given_notes + _bound_notes(work, names)
    measurement = [e for e in src.effects if e.stage == 'measurement']
    final = _rebuilt(src, work.base, (*work.effects, *measurement),
                     src.description or f'fitted by exact model fit: {ms.text}')
    notes += _measurement_effects(final, data, given)
    final.reset()
    return FitOutcome(ms.text, final, one_step_rmse(final, data), names, notes, time.perf_counter() - t_start)
