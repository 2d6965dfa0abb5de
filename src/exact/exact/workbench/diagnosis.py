"""``diagnose``: where a model fails, which physical effect is missing, and what stays unexplained.

Procedure for a model A and a dataset (fit and held-out episodes):

1. Reference: A with its own continuous parameters refitted on the fit episodes (a model from a YAML may
   simply have stale parameters; that is reported, and the reference keeps it from passing as a missing
   effect). Its residual is analysed joint by joint (``exact.workbench.analysis``): dependence on the
   command, direction, joint angles, the other joints' commands and every measured signal of the data (payload,
   oil temperature, pressures, ..., and time since the start of the recording), autocorrelation and
   residual-command cross-correlation with the 99 % band.
2. Candidates: every registered effect type that can be fitted from valve commands, joints and the signals the
   data carry (``exact.workbench.candidates``; user effects registered with ``@register_effect`` or named as
   ``candidates``; an effect reading a signal, ``inputs = ('oil_temperature',)``, only when the data carry it),
   except those A already has on a joint. Each is added to the reference and fitted
   (``exact.workbench.fitting.init_effect``: grid start, discrete sweep, least squares with the joint's
   base), for every joint separately (flow sharing, which couples joints, for all at once).
3. Scoring, per joint: the held-out free-run joint-position RMSE of the reference against reference +
   candidate; ``reduction`` = 1 - after / before. A candidate counts (``significant``) when it cuts the
   error by at least ``min_reduction`` (10 %) and ``min_cut`` [rad], improves the one-step fit on the fit
   episodes beyond chance (nested-model F-test, p < ``p_max``) and does not worsen the held-out one-step
   error. Candidates are ranked by reduction; the first significant one is the missing effect, with its
   evidence in words and its fitted parameters. Near ties (free-run RMSE within ``tie``, 15 %, of the best
   significant candidate's) go to the candidate with the smaller held-out one-step error: two effects on
   one joint (a delay and a dead zone) are each approximated by a third (a slew limit) about as well in free
   run, but not step by step.
4. Not explained: a residual dependence of the reference that no significant candidate removes (after
   adding it the test is no longer significant) is reported with the variable the residual still depends
   on, instead of calling the model fine. "Nothing missing" means: no significant candidate and no
   residual structure.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from exact.config import ConfigError
from exact.constants import JOINT_NAMES
from exact.hydraulics import FULL, ValveModel
from exact.workbench.analysis import AnalysisConfig, JointResidual, analyse
from exact.workbench.candidates import Candidate, Context, candidate_for, missing_inputs, registered_candidates
from exact.workbench.data import Dataset, SegmentSet
from exact.workbench.fitting import (
    POLISH,
    FitOutcome,
    Refined,
    context,
    fit_model,
    free_names,
    init_effect,
    joint_of,
    refine,
)
from exact.workbench.metrics import Evaluation, evaluate
from exact.workbench.spec import ModelSpec, Term, parse_term, with_effect


@dataclass(frozen=True)
class DiagnoseConfig:
    """Thresholds of ``diagnose``.

    Attributes:
        min_reduction: Smallest relative cut of the held-out free-run RMSE of a significant candidate.
        min_cut: Smallest absolute cut of that RMSE [rad].
        p_max: Largest F-test p-value (one-step fit on the fit episodes, candidate vs reference).
        analysis: Thresholds of the residual tests.
        polish: Free-run polish of the reference and of every candidate (``exact.workbench.fitting``).
        tie: Significant candidates whose held-out free-run RMSE is within this fraction of the best one's
            are near ties (the spread between episodes); the smallest held-out one-step error ranks first.
    """

    min_reduction: float = 0.10
    min_cut: float = 2e-4
    p_max: float = 1e-3
    analysis: AnalysisConfig = AnalysisConfig()
    polish: bool = POLISH
    tie: float = 0.15

    def __post_init__(self) -> None:
        if not 0 <= self.min_reduction < 1 or self.min_cut < 0 or not 0 < self.p_max < 1:
            raise ValueError('min_reduction in [0, 1), min_cut >= 0 and p_max in (0, 1) required')


@dataclass
class CandidateResult:
    """One candidate effect on one joint.

    Attributes:
        joint: Joint name.
        effect: Effect name ('dead_zone').
        term: How to add it to a model spec ('dead_zone@boom').
        params: Fitted parameters of the joint (and the effect's global ones) by short name, plus derived
            identifiable quantities (asymmetry 'ratio', flow sharing 'share').
        summary: The fitted parameters in words ('width = 0.15 of full command').
        rmse_before: Held-out free-run RMSE of the reference [rad].
        rmse_after: The same with the candidate [rad].
        one_step_before: Held-out one-step RMSE of the reference [rad/s].
        one_step_after: The same with the candidate [rad/s].
        p_value: F-test p-value of the one-step improvement on the fit episodes.
        significant: Counts as a missing effect (thresholds in ``DiagnoseConfig``).
        evidence: Why, in words.
        removes: Residual structure of the reference it removes (test keys, 'xcorr', 'acorr').
    """

    joint: str
    effect: str
    term: str
    params: dict[str, float]
    summary: str
    rmse_before: float
    rmse_after: float
    one_step_before: float
    one_step_after: float
    p_value: float
    significant: bool = False
    evidence: str = ''
    removes: list[str] = field(default_factory=list)

    @property
    def reduction(self) -> float:
        """1 - after / before of the held-out free-run RMSE."""
        return 1.0 - self.rmse_after / self.rmse_before if self.rmse_before > 0 else 0.0

    @property
    def factor(self) -> float:
        """before / after of the held-out free-run RMSE."""
        return self.rmse_before / self.rmse_after if self.rmse_after > 0 else np.inf

    def to_dict(self) -> dict:
        return {'effect': self.effect, 'term': self.term, 'params': self.params, 'summary': self.summary,
                'free_run_rmse_before': self.rmse_before, 'free_run_rmse_after': self.rmse_after,
                'reduction': self.reduction, 'factor': None if not np.isfinite(self.factor) else self.factor,
                'one_step_rmse_before': self.one_step_before, 'one_step_rmse_after': self.one_step_after,
                'p_value': self.p_value, 'significant': self.significant, 'evidence': self.evidence,
                'removes': self.removes}


@dataclass
class JointDiagnosis:
    """The diagnosis of one joint.

    Attributes:
        joint: Joint name.
        given: Held-out free-run and one-step (fit %, RMSE, worst) of the model as given.
        reference: The same for the refitted reference.
        residual: Residual analysis of the reference.
        candidates: Ranked candidates (largest reduction first).
        missing: The first significant candidate, or None.
        not_explained: With no missing effect: residual dependences no candidate removes ({'variable', 'label',
            'text'}): structure that no known effect explains.
        verdict: One line.
        remaining: With a missing effect: the reference's residual dependences no significant candidate removes
            (they may go with the next round's effect).
    """

    joint: str
    given: dict
    reference: dict
    residual: JointResidual
    candidates: list[CandidateResult]
    missing: CandidateResult | None
    not_explained: list[dict]
    verdict: str
    remaining: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {'metrics': {'given': self.given, 'reference': self.reference},
                'residual': self.residual.to_dict(),
                'candidates': [c.to_dict() for c in self.candidates],
                'missing': None if self.missing is None else self.missing.to_dict(),
                'not_explained': self.not_explained, 'remaining': self.remaining,
                'nothing_missing': self.missing is None and not self.not_explained,
                'verdict': self.verdict}


@dataclass
class Diagnosis:
    """Result of ``diagnose``.

    Attributes:
        spec: The diagnosed model's spec.
        model: The model as given (fitted if the spec was not a YAML).
        reference: The refitted reference.
        joints: Per joint the diagnosis, in joint order.
        skipped: Registered effects not tried, with the reason.
        data: ``Dataset.summary()``.
        config: The thresholds.
        models: Reference + candidate models by candidate effect name (for reports).
        notes: Remarks (stale parameters).
    """

    spec: str
    model: ValveModel
    reference: ValveModel
    joints: list[JointDiagnosis]
    skipped: dict[str, str]
    data: dict
    config: DiagnoseConfig
    models: dict[str, ValveModel] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def joint(self, name: str) -> JointDiagnosis:
        return self.joints[JOINT_NAMES.index(name)]

    @property
    def nothing_missing(self) -> bool:
        """No joint has a missing effect or unexplained structure."""
        return all(j.missing is None and not j.not_explained for j in self.joints)

    def suggestion(self) -> str | None:
        """The spec with every joint's missing effect added ('linear+delay@boom,stick'), or None."""
        adds: dict[str, list[str]] = {}
        for jd in self.joints:
            if jd.missing is not None:
                adds.setdefault(jd.missing.term.partition('@')[0], []).append(jd.joint)
        if not adds:
            return None
        terms = []
        coupled = {jd.missing.term.partition('@')[0]: jd.missing.term for jd in self.joints
                   if jd.missing is not None and jd.missing.term.count(',')}
        for eff, joints in adds.items():
            terms.append(coupled.get(eff, f'{eff}@{",".join(joints)}'))
        return '+'.join([self.spec] + terms)

    def ranked(self) -> list[CandidateResult]:
        """Significant candidates of all joints: each joint's missing effect (largest reduction first), then the
        other significant ones (largest reduction first)."""
        first = sorted([jd.missing for jd in self.joints if jd.missing is not None], key=lambda c: -c.reduction)
        rest = [c for jd in self.joints for c in jd.candidates if c.significant and c not in first]
        return first + sorted(rest, key=lambda c: -c.reduction)

    def to_dict(self) -> dict:
        cfg = self.config
        return {'model': self.spec, 'data': self.data, 'notes': self.notes, 'skipped_candidates': self.skipped,
                'thresholds': {'min_reduction': cfg.min_reduction, 'min_cut_rad': cfg.min_cut, 'p_max': cfg.p_max,
                               'residual_p_max': cfg.analysis.p_max, 'residual_r2_min': cfg.analysis.r2_min,
                               'corr_min': cfg.analysis.corr_min, 'lags': cfg.analysis.lags},
                'nothing_missing': self.nothing_missing, 'suggestion': self.suggestion(),
                'joints': {jd.joint: jd.to_dict() for jd in self.joints}}

    def format(self) -> str:
        """Readable report: per joint the verdict, the ranked candidates and what stays unexplained."""
        d = self.data
        lines = [f'diagnosis of {self.spec}: fit on {d["fit"]["segments"]} segments ({d["fit"]["samples"]} samples), '
                 f'scored on {d["heldout"]["segments"]} held-out segments ({d["heldout"]["samples"]} samples)']
        lines += [f'note: {n}' for n in self.notes]
        for jd in self.joints:
            lines.append('')
            g = jd.reference['free_run']
            lines.append(f'{jd.joint}: free-run RMSE {g["rmse"]:.4g} rad (fit {g["fit_pct"]:.1f} %), one-step RMSE '
                         f'{jd.reference["one_step"]["rmse"]:.4g} rad/s')
            lines.append(f'  verdict: {jd.verdict}')
            shown = [c for c in jd.candidates if c.significant] or jd.candidates[:3]
            for rank, c in enumerate(jd.candidates, 1):
                if c not in shown and rank > 3:
                    continue
                mark = '*' if c.significant else ' '
                lines.append(f'  {mark}{rank:2d}. {c.effect:<14s} {c.summary:<44s} free-run RMSE '
                             f'{c.rmse_before:.4g} -> {c.rmse_after:.4g} rad ({-100 * c.reduction:+.0f} %)')  # change
                if c.significant and c.evidence:
                    lines.append(f'       {c.evidence}')
            for ne in jd.not_explained:
                lines.append(f'  not explained: {ne["text"]}')
            for ne in jd.remaining:
                lines.append(f'  also: {ne["text"]}')
        if self.skipped:
            lines.append('')
            lines += [f'not tried: {k}: {v}' for k, v in self.skipped.items()]
        sug = self.suggestion()
        lines.append('')
        if sug:
            lines.append(f'next: exact model fit ... --model {sug!r}')
        elif self.nothing_missing:
            lines.append('nothing missing: no candidate effect cuts the held-out error and the residual shows no '
                         'structure')
        else:
            lines.append('structure remains that no known effect removes (see "not explained"): write an effect '
                         'for it (exact.workbench docstring) and pass it with --candidate')
        return '\n'.join(lines)


# ---------------------------------------------------------------------------------------------------------
# words


def _fmt(x: float) -> str:
    return f'{x:.3g}'


def _joint_params(model: ValveModel, effect_name: str, joint: str) -> dict[str, float]:
    e = model.effect(effect_name)
    out = {}
    for _key, j, spec in e.param_keys():
        if j is None or j == joint:
            out[spec.name] = float(e.get(spec.name, j))
    return out


def summarise(name: str, params: dict[str, float], model: ValveModel, joint: str) -> tuple[str, dict[str, float]]:
    """(words, derived quantities) of a candidate's fitted parameters."""
    p = params
    extra: dict[str, float] = {}
    if name == 'delay':
        return f'delay = {p["delay_s"]:.3g} s', extra
    if name == 'lag':
        return f'spool lag tau = {p["tau_s"]:.3g} s', extra
    if name == 'slew':
        return f'slew limit = {p["max_rate"]:.3g} full deflections/s', extra
    if name == 'dead_zone':
        return f'dead zone width = {p["width"]:.3f} of full command', extra
    if name == 'saturation':
        return f'max speed = {p["max_speed"]:.3g} rad/s', extra
    if name == 'asymmetry':
        ratio = p['gain_pos'] / p['gain_neg'] if p['gain_neg'] > 0 else np.inf
        extra['ratio'] = float(ratio)
        return f'gain +/- ratio = {ratio:.3f}', extra
    if name == 'geometry':
        return f'gain 1 {p["c1"]:+.3f} cos q {p["s1"]:+.3f} sin q', extra
    if name == 'flow_sharing':
        share = p['lpm_per_rad_s'] / p['pump_lpm']
        extra['share'] = float(share)
        return f'needs {share:.3g} pump capacities per rad/s', extra
    if name == 'leak':
        return f'drift = {p["drift"]:+.3g} rad/s at any command, neutral included', extra
    if name == 'payload':
        return f'k_pos = {p["k_pos"]:.3g}, k_neg = {p["k_neg"]:.3g} per payload unit', extra
    if name == 'oil_temperature':
        e = model.effect(next(x.name for x in model.effects if type(x).type_name == 'oil_temperature'))
        ref, beta = e.options.ref_c, e.options.beta
        cold, hot = (float(np.exp(p['n'] * beta * (t - ref))) for t in (ref - 35.0, ref + 20.0))
        return (f'speed ~ viscosity^-n, n = {p["n"]:.3g}: x{cold:.2f} at {ref - 35:.0f} degC, x{hot:.2f} at '
                f'{ref + 20:.0f} degC'), extra
    return ', '.join(f'{k} = {_fmt(v)}' for k, v in p.items()), extra


def _shape_near_neutral(test, a_sign: float) -> tuple[float, float] | None:
    """Mean residual relative to the motion direction in the bins near neutral and far from it."""
    if test is None or not len(test.centers):
        return None
    c, v = test.centers, test.values
    rel = -np.sign(c) * v * a_sign  # > 0: residual against the commanded motion
    near = (np.abs(c) > 0) & (np.abs(c) < 0.35 * FULL)
    far = np.abs(c) >= 0.6 * FULL
    return (float(rel[near].mean()) if near.any() else 0.0, float(rel[far].mean()) if far.any() else 0.0)


def evidence(cand: Candidate, res: CandidateResult, jr: JointResidual, model: ValveModel, dt: float) -> str:
    """The evidence for a candidate on a joint, in words (residual signature + error cut)."""
    joint = res.joint
    a_sign = float(np.sign(model.base.get('a', joint)) or 1.0)
    parts = []
    name = cand.name
    xc = jr.xcorr
    if name == 'delay' or name in ('lag', 'slew'):
        if xc.peak_lag > 0 and abs(xc.peak) > xc.band:
            what = 'input delay' if name == 'delay' else 'missing spool dynamics'
            parts.append(f'{joint}: residual-command cross-correlation peaks at lag +{xc.peak_lag} '
                         f'({xc.peak_lag * dt:.1f} s), outside the 99% band: {what}')
        elif jr.acorr.significant:
            parts.append(f'{joint}: residual autocorrelated up to lag {max(jr.acorr.significant)}: missing dynamics')
    elif name in ('dead_zone', 'saturation'):
        t = jr.test('command')
        shape = _shape_near_neutral(t, a_sign)
        if shape is not None and t is not None:
            near, far = shape
            if name == 'dead_zone' and near > 0:
                parts.append(f'{joint}: residual against the command is opposite to the command near neutral '
                             f'(|V - 8190| < {0.35 * FULL:.0f} counts; explains {100 * t.r2:.0f}% of the residual '
                             f'power): dead zone')
            if name == 'saturation' and far > 0:
                parts.append(f'{joint}: residual against the motion grows with |V - 8190| above {0.6 * FULL:.0f} '
                             f'counts (command explains {100 * t.r2:.0f}% of the residual power): saturation')
    elif name == 'asymmetry':
        t = jr.test('direction')
        if t is not None and len(t.values) == 2:
            g = dict(zip(np.sign(t.centers), t.values))
            parts.append(f'{joint}: the measured/model speed ratio is {g.get(1.0, 1):.2f} moving + and '
                         f'{g.get(-1.0, 1):.2f} moving - ({100 * t.r2:.0f}% of the residual power): direction '
                         f'asymmetry')
    elif name == 'geometry':
        t = jr.test(f'angle:{joint}')
        if t is not None and len(t.values):
            parts.append(f'{joint}: the measured/model speed ratio varies with the {joint} angle from '
                         f'{t.values.min():.2f} to {t.values.max():.2f} ({100 * t.r2:.0f}% of the residual power): '
                         f'joint-angle dependence')
    elif name == 'flow_sharing':
        t = jr.test('others')
        if t is not None and len(t.values) >= 2:
            parts.append(f'{joint}: the measured/model speed ratio falls from {t.values[0]:.2f} with the other levers '
                         f'near neutral to {t.values[-1]:.2f} with {t.centers[-1]:.1f} full deflections on them '
                         f'({100 * t.r2:.0f}% of the residual power): flow sharing')
    elif name == 'leak':
        still = (jr.model_velocity == 0.0) & np.isfinite(jr.residual)
        if still.sum() >= 10:
            parts.append(f'{joint}: where the model stands still ({int(still.sum())} samples, valve within its dead '
                         f'zone) the joint moves at {float(np.mean(jr.residual[still])):+.3g} rad/s on average: '
                         f'a leak')
    elif name == 'payload':
        t = jr.test('payload')
        if t is not None and len(t.values):
            parts.append(f'{joint}: the measured/model speed ratio varies with the payload from {t.values.min():.2f} '
                         f'to {t.values.max():.2f}: payload dependence')
    for signal in (n for n in cand.inputs if n != 'payload'):
        t = jr.test(signal)
        if t is not None and len(t.values):
            parts.append(f'{joint}: the residual depends on {signal}: measured/model speed ratio '
                         f'{t.values.min():.2f} to {t.values.max():.2f} over {_span(t)} '
                         f'({100 * t.r2:.0f}% of the residual power)')
    if not parts and res.removes:
        labels = [_structure_label(k, jr, dt) for k in res.removes]
        parts.append(f'{joint}: removes the residual\'s dependence on {", ".join(labels)}')
    parts.append(f'adding {res.summary} cuts {joint} free-run RMSE {res.rmse_before:.3g} -> {res.rmse_after:.3g} '
                 f'rad ({res.factor:.1f}x)')
    return '; '.join(parts)


def _span(t) -> str:
    """'15-70 degC': the range of a test's variable."""
    return f'{t.span[0]:.3g}-{t.span[1]:.3g}' + (f' {t.unit}' if t.unit else '')


def _is_signal(key: str) -> bool:
    return key not in ('command', 'direction', 'others', 'xcorr', 'acorr') and not key.startswith('angle:')


def _structure_label(key: str, jr: JointResidual, dt: float) -> str:
    if key == 'xcorr':
        return f'the command {jr.xcorr.peak_lag:+d} steps ({jr.xcorr.peak_lag * dt:+.1f} s) earlier ' \
               f'(cross-correlation {jr.xcorr.peak:+.2f})'
    if key == 'acorr':
        c = jr.acorr
        lag = max(c.significant, key=lambda k: abs(c.values[k])) if c.significant else c.peak_lag
        return f'its own past (autocorrelation {c.values[lag]:+.2f} at lag {lag})'
    t = jr.test(key)
    return t.label if t is not None else key


# ---------------------------------------------------------------------------------------------------------
# the procedure


def _metrics(ev: Evaluation, j: int) -> dict:
    f, o = ev.free_run, ev.one_step
    return {'free_run': {'fit_pct': float(f.fit[j]), 'rmse': float(f.rmse[j]), 'worst': float(f.worst[j])},
            'one_step': {'fit_pct': float(o.fit[j]), 'rmse': float(o.rmse[j]), 'worst': float(o.worst[j])}}


def _candidate_list(model: ValveModel, ds: Dataset, extra: Sequence[str | Candidate],
                    only: Sequence[str] | None) -> tuple[list[Candidate], dict[str, str]]:
    cands, skipped = registered_candidates(ds.signals)
    for x in extra:
        if isinstance(x, Candidate):
            c = x
        else:
            term = parse_term(x, 'candidate')
            c = candidate_for(term.cls, term.plugin, term.plugin_file)
        why = missing_inputs(c, ds.signals)
        if why:
            skipped[c.name] = why
            continue
        cands = [k for k in cands if k.cls is not c.cls] + [c]
    if only is not None:
        known = {c.name for c in cands} | {c.term for c in cands} | set(skipped)
        bad = [o for o in only if o not in known]
        if bad:
            raise ConfigError(f'candidates: unknown {bad}; known: {sorted(c.name for c in cands)}')
        cands = [c for c in cands if c.name in only or c.term in only]
    return cands, skipped


@dataclass
class _Reference:
    """Step 1 of ``diagnose``: the model as given and the refitted reference, with their held-out scores.

    Attributes:
        given_fit: ``fit_model``'s outcome for the model as given (fitted if it was a spec).
        optimum: The one-step optimum of the given model's own parameters: the F-tests' reference and every
            candidate's start.
        ref: The reference scored against (``optimum``, or with the free-run polish).
        ev_given, ev_ref: Held-out scores of the given model and of the reference.
        notes: Stale parameters of a model used as given.
        n_fit, p_ref: Per joint (4,) the fit samples and the reference's free parameters (the F-tests'
            degrees of freedom).
    """

    given_fit: FitOutcome
    optimum: Refined
    ref: Refined
    ev_given: Evaluation
    ev_ref: Evaluation
    notes: list[str]
    n_fit: np.ndarray
    p_ref: np.ndarray

    @property
    def model(self) -> ValveModel:
        return self.ref.model


def _reference(model: str | ModelSpec | ValveModel, fit_data: SegmentSet, held: SegmentSet,
               config: DiagnoseConfig) -> _Reference:
    """The given model (fitted if a spec), its own parameters refitted, and a note where that alone helps."""
    given_fit = fit_model(model, fit_data, refit=False, polish=config.polish)
    given = given_fit.model
    names = free_names(given)
    optimum = refine(given, names, fit_data, max_nfev=100)
    if given_fit.fitted or not config.polish:
        ref = Refined(given.copy(), fit_data.rss(given)) if given_fit.fitted else optimum
    else:
        ref = refine(optimum.model, names, fit_data, max_nfev=40, integrate=True)
    ev_given, ev_ref = evaluate(given, held), evaluate(ref.model, held)
    notes = []
    for j, joint in enumerate(JOINT_NAMES):
        a, b = ev_given.free_run.rmse[j], ev_ref.free_run.rmse[j]
        if b < (1 - config.min_reduction) * a and a - b > config.min_cut:
            notes.append(f'{joint}: refitting the model\'s own parameters alone cuts the free-run RMSE '
                         f'{a:.3g} -> {b:.3g} rad: its parameters do not match these data')
    p_ref = np.zeros(4)
    for n in free_names(ref.model):
        if joint_of(n) is not None:
            p_ref[joint_of(n)] += 1
    return _Reference(given_fit, optimum, ref, ev_given, ev_ref, notes, fit_data.w.sum(axis=0), p_ref)


def f_test(rss_before: float, rss_after: float, n_new: int, df2: float) -> float:
    """p-value of the nested-model F-test: ``n_new`` added parameters cut the RSS ``rss_before`` ->
    ``rss_after`` with ``df2`` residual degrees of freedom left (1 when nothing was gained)."""
    drop = rss_before - rss_after
    if drop <= 0 or rss_after <= 0 or n_new <= 0:
        return 1.0
    return float(stats.f.sf((drop / n_new) / (rss_after / df2), n_new, df2))


def _applicable_joints(cand: Candidate, ref: ValveModel) -> list[str]:
    """The joints ``cand`` may be tried on: those the reference does not already have it on (a coupled
    effect only where the reference has none)."""
    have = {j for e in ref.effects if type(e) is cand.cls for j in e.joints}
    if cand.coupled and have:
        return []
    return [j for j in cand.joints if j not in have]


def _score(cand: Candidate, fitted: Refined, mc: ValveModel, joints: list[str], ref: _Reference,
           ev_c: Evaluation, res_ref: list[JointResidual], res_c: dict[str, JointResidual],
           config: DiagnoseConfig, dt: float) -> list[CandidateResult]:
    """Step 3: the ``CandidateResult`` of a fitted candidate on each of its joints."""
    name = _effect_name(mc, cand)
    n_new = sum(1 for p in cand.cls.params if p.per_joint and p.name not in cand.fixed)
    out = []
    for joint in joints:
        j = JOINT_NAMES.index(joint)
        params = _joint_params(mc, name, joint)
        summary, extra = summarise(cand.name, params, mc, joint)
        p_val = f_test(ref.optimum.rss[j], fitted.rss[j], n_new, max(ref.n_fit[j] - ref.p_ref[j] - n_new, 1))
        before, after = float(ref.ev_ref.free_run.rmse[j]), float(ev_c.free_run.rmse[j])
        term = f'{cand.term}@{",".join(joints)}' if cand.coupled else f'{cand.term}@{joint}'
        r = CandidateResult(joint, cand.name, term, {**params, **extra}, summary, before, after,
                            float(ref.ev_ref.one_step.rmse[j]), float(ev_c.one_step.rmse[j]), p_val)
        r.removes = [k for k in res_ref[j].structure if k not in res_c[joint].structure]
        r.significant = (r.reduction >= config.min_reduction and before - after >= config.min_cut
                         and p_val < config.p_max and r.one_step_after <= 1.01 * r.one_step_before)
        if r.significant:
            r.evidence = evidence(cand, r, res_ref[j], ref.model, dt)
        out.append(r)
    return out


def _try_candidates(ref: _Reference, cands: list[Candidate], views: tuple[SegmentSet, SegmentSet, SegmentSet],
                    res_ref: list[JointResidual], config: DiagnoseConfig, skipped: dict[str, str]
                    ) -> tuple[list[list[CandidateResult]], dict[str, ValveModel]]:
    """Steps 2 and 3: every candidate added to the reference, fitted and scored; per joint its results, and
    the reference + candidate models by candidate name (unusable candidates go to ``skipped``)."""
    fit_data, held, all_data = views
    ctx = context(fit_data)
    results: list[list[CandidateResult]] = [[] for _ in range(4)]
    models: dict[str, ValveModel] = {'reference': ref.model}
    for cand in cands:
        joints = _applicable_joints(cand, ref.model)
        if not joints:
            continue
        try:
            fitted, joints = _fit_candidate(ref.optimum, cand, joints, fit_data, ctx)
        except (ValueError, KeyError) as exc:
            skipped[cand.name] = f'not applicable: {exc}'
            continue
        mc = fitted.model
        if config.polish:
            mc = refine(mc, free_names(mc, joints), fit_data, max_nfev=40, integrate=True).model
        models[cand.name] = mc
        res_c = {r.joint: r for r in analyse(mc, all_data, config.analysis, [JOINT_NAMES.index(j) for j in joints])}
        for r in _score(cand, fitted, mc, joints, ref, evaluate(mc, held), res_ref, res_c, config, fit_data.dt):
            results[JOINT_NAMES.index(r.joint)].append(r)
    return results, models


def _verdict(missing: CandidateResult | None, not_explained: list[dict], config: DiagnoseConfig) -> str:
    """The joint's verdict line."""
    if missing is not None:
        return f'missing: {missing.effect} ({missing.summary})'
    if not_explained:
        return 'no known effect cuts the error, but the residual still depends on ' + \
            ', '.join(ne['label'] for ne in not_explained)
    return (f'nothing missing: no candidate cuts the held-out free-run RMSE by >= {100 * config.min_reduction:.0f}% '
            f'and the residual shows no structure')


def _joint_diagnosis(j: int, results: list[CandidateResult], jr: JointResidual, ref: _Reference,
                     config: DiagnoseConfig, dt: float) -> JointDiagnosis:
    """Step 3's ranking and step 4 for one joint: the missing effect and the structure left unexplained."""
    joint = JOINT_NAMES[j]
    ranked = _rank(results, config.tie)
    missing = next((c for c in ranked if c.significant), None)
    removed = {k for c in ranked if c.significant for k in c.removes}
    left = []
    for k in jr.structure:
        if k in removed:
            continue
        # a candidate that removes it and improves the one-step fit, but not the free run
        step_only = [c for c in ranked if k in c.removes and c.p_value < config.p_max
                     and c.one_step_after < c.one_step_before]
        left.append({'variable': k, 'label': _structure_label(k, jr, dt),
                     'text': _unexplained_text(joint, k, jr, dt, missing, step_only[0] if step_only else None),
                     'one_step_only': step_only[0].effect if step_only else None})
    left.sort(key=lambda d: -_strength(d['variable'], jr))
    # with a missing effect found, what its fit does not remove may go with the next round's effect
    not_explained, remaining = (left, []) if missing is None else ([], left)
    return JointDiagnosis(joint, _metrics(ref.ev_given, j), _metrics(ref.ev_ref, j), jr, ranked, missing,
                          not_explained, _verdict(missing, not_explained, config), remaining)


def diagnose(ds: Dataset, model: str | ModelSpec | ValveModel, candidates: Sequence[str | Candidate] = (),
             only: Sequence[str] | None = None, config: DiagnoseConfig = DiagnoseConfig()) -> Diagnosis:
    """Diagnose ``model`` on ``ds`` (procedure in the module docstring).

    Args:
        ds: The data.
        model: Spec (fitted first), model YAML / plant name (used as given) or a ``ValveModel``.
        candidates: Extra candidate effects: spec terms ('my_effects.py:Stiction') or ``Candidate``s.
        only: Restrict the candidates to these effect names.
        config: Thresholds.
    """
    views = ds.view('fit'), ds.view('heldout'), ds.view('all')
    ref = _reference(model, views[0], views[1], config)
    res_ref = analyse(ref.model, views[2], config.analysis)
    cands, skipped = _candidate_list(ref.model, ds, candidates, only)
    results, models = _try_candidates(ref, cands, views, res_ref, config, skipped)
    joints = [_joint_diagnosis(j, results[j], res_ref[j], ref, config, ds.dt) for j in range(4)]
    return Diagnosis(ref.given_fit.spec, ref.given_fit.model, ref.model, joints, skipped, ds.summary(), config,
                     models, ref.notes)


def _fit_candidate(ref: Refined, cand: Candidate, joints: list[str], data: SegmentSet, ctx: Context
                   ) -> tuple[Refined, list[str]]:
    """Reference + candidate on ``joints``, fitted. A coupled effect keeps only the joints it helps: while some
    joint's one-step fit does not improve, the one it suits least is taken out and it is fitted again
    (backward elimination down to two joints)."""
    while True:
        term = Term(f'{cand.term}@{",".join(joints)}', cand.cls, cand.plugin, cand.plugin_file, tuple(joints),
                    options=dict(cand.options))
        trial, _ = with_effect(ref.model, term)
        fitted = init_effect(trial, _effect_name(trial, cand), data, ctx)
        if not cand.coupled:
            return fitted, joints
        idx = [JOINT_NAMES.index(j) for j in joints]
        ratio = fitted.rss[idx] / np.maximum(ref.rss[idx], 1e-300)
        if np.all(ratio < 1 - 1e-3):
            return fitted, joints
        if len(joints) <= 2:
            # coupling one joint to nothing is no coupling (flow sharing of one joint is a saturation)
            raise ValueError(f'it does not improve the fit of two joints together ({", ".join(joints)})')
        joints = [j for j, r in zip(joints, ratio) if r != ratio.max()] if np.sum(ratio == ratio.max()) < len(joints) \
            else joints[:-1]


def _rank(results: list[CandidateResult], tie: float) -> list[CandidateResult]:
    """Largest free-run reduction first; among significant candidates whose free-run RMSE is within ``tie``
    of the best one's, the one with the smallest held-out one-step error goes first."""
    ranked = sorted(results, key=lambda c: -c.reduction)
    sig = [c for c in ranked if c.significant]
    if len(sig) < 2:
        return ranked
    near = [c for c in sig if c.rmse_after <= sig[0].rmse_after * (1.0 + tie)]
    first = min(near, key=lambda c: c.one_step_after)
    return [first] + [c for c in ranked if c is not first]


def _effect_name(model: ValveModel, cand: Candidate) -> str:
    for e in model.effects:
        if type(e) is cand.cls:
            return e.name
    raise KeyError(f'{cand.name} not in the model')


def _strength(key: str, jr: JointResidual) -> float:
    """Size of a residual structure for sorting: the test's r2, or the squared peak correlation."""
    if key == 'xcorr':
        return jr.xcorr.peak ** 2
    if key == 'acorr':
        return max((jr.acorr.values[k] ** 2 for k in jr.acorr.significant), default=0.0)
    t = jr.test(key)
    return t.r2 if t is not None else 0.0


def _unexplained_text(joint: str, key: str, jr: JointResidual, dt: float, missing: CandidateResult | None,
                      step_only: CandidateResult | None = None) -> str:
    label = _structure_label(key, jr, dt)
    t = jr.test(key)
    how = ''
    if t is not None:
        over = _span(t) if _is_signal(key) else 'its range'
        if t.kind == 'gain' and len(t.values):
            how = f' (measured/model speed ratio {t.values.min():.2f} to {t.values.max():.2f} over {over}, ' \
                  f'{100 * t.r2:.0f}% of the residual power)'
        elif len(t.values):
            how = f' (mean residual {t.values.min():+.3g} to {t.values.max():+.3g} rad/s over its range, ' \
                  f'{100 * t.r2:.0f}% of the residual power)'
    if step_only is not None:
        c = step_only
        return (f'{joint}: the residual depends on {label}{how}; adding {c.effect} ({c.summary}) removes that and cuts '
                f'the one-step error {c.one_step_before:.3g} -> {c.one_step_after:.3g} rad/s, but not the free-run '
                f'error ({c.rmse_before:.3g} -> {c.rmse_after:.3g} rad): another missing effect dominates the free run')
    if missing is not None:
        return f'{joint}: the residual also depends on {label}{how}, which adding {missing.effect} alone does not ' \
               f'remove: diagnose again after adding it'
    return f'{joint}: the residual still depends on {label}{how}; no known effect removes it'
