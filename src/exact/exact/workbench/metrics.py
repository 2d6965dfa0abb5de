"""Scoring models against measurements: free-run simulation and one-step prediction, and ``compare``.

Two questions, two scores (as in MATLAB's ``compare``, which defaults to simulation):

- free run: the joint positions simulated from the recorded valve commands alone, starting at the measured
  initial state of each held-out segment (explicit Euler, ``ValveModel.simulate``; joints stop at the data's
  joint limits like the virtual excavator's). Errors accumulate, so this is what a policy pretested on the
  model experiences.
- one step: the velocity the model predicts for each step at the measured positions, against the
  forward-difference velocity of the measured positions.

Per joint: NRMSE fit % = 100 * (1 - ||y - yhat|| / ||y - mean(y)||) (pooled over the held-out segments),
RMSE and the worst absolute error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from exact.constants import JOINT_NAMES
from exact.hydraulics import ValveModel
from exact.workbench.data import Dataset, Segment, SegmentSet, as_view
from exact.workbench.fitting import POLISH, FitOutcome, fit_model
from exact.workbench.spec import ModelSpec


def free_run(model: ValveModel, seg: Segment, limits: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Simulated positions (N, 4) [rad] of ``seg`` from its measured first sample and its valve commands.

    ``out[n]`` is the position at which command n acts (``out[0]`` = the measured q[0]), comparable with
    ``seg.q[n]``. The model's effects see the segment's measured signals. With ``limits`` (lower, upper) [rad] a
    joint stops at a limit, as on the virtual excavator.
    """
    dt = model.dt
    q0 = seg.q[0].copy()
    sig = model.signals(None, seg.signals, len(seg))  # the segment's measured signals (payload, time, ...)
    if model.uses_position:
        m = model.copy()
        m.reset()
        n = len(seg)
        out = np.empty((n, 4))
        q = q0
        lo, hi = limits if limits is not None else (None, None)
        for i in range(n):
            out[i] = q
            q = q + dt * m.step(seg.valve[i], q, signals=sig.row(i))
            if lo is not None:
                q = np.clip(q, lo, hi)
        return out
    qdot = model.predict_velocity(seg.valve, None, signals=sig)
    out = np.add.accumulate(np.vstack([q0[None], dt * qdot[:-1]]), axis=0)
    if limits is None:
        return out
    lo, hi = limits
    if np.all((out >= lo) & (out <= hi)):
        return out
    res = np.empty_like(out)
    for j in range(4):
        if np.all((out[:, j] >= lo[j]) & (out[:, j] <= hi[j])):
            res[:, j] = out[:, j]
            continue
        col = np.empty(len(out))
        x = float(q0[j])
        a, b = float(lo[j]), float(hi[j])
        step = (dt * qdot[:, j]).tolist()
        for i in range(len(out)):
            col[i] = x
            x = min(max(x + step[i], a), b)
        res[:, j] = col
    return res


@dataclass
class Metrics:
    """Per-joint scores (4,) of one signal.

    Attributes:
        fit: NRMSE fit [%] (100 = perfect, 0 = as good as the mean, negative = worse).
        rmse: Root-mean-square error [rad or rad/s].
        worst: Largest absolute error [rad or rad/s].
        n: Samples per joint.
    """

    fit: np.ndarray
    rmse: np.ndarray
    worst: np.ndarray
    n: np.ndarray

    @classmethod
    def of(cls, y: Sequence[np.ndarray], yhat: Sequence[np.ndarray], w: Sequence[np.ndarray] | None = None
           ) -> Metrics:
        """Pooled scores of lists of (N_i, 4) measured and modelled arrays (``w``: 0 leaves a sample out)."""
        y_all = np.concatenate(list(y))
        e_all = y_all - np.concatenate(list(yhat))
        m = np.ones_like(y_all, bool) if w is None else np.concatenate(list(w)) > 0
        fit, rmse, worst, n = (np.full(4, np.nan) for _ in range(4))
        for j in range(4):
            yj, ej = y_all[m[:, j], j], e_all[m[:, j], j]
            n[j] = len(yj)
            if not len(yj):
                continue
            spread = np.linalg.norm(yj - yj.mean())
            fit[j] = 100.0 * (1.0 - np.linalg.norm(ej) / spread) if spread > 0 else np.nan
            rmse[j] = np.sqrt(np.mean(ej ** 2))
            worst[j] = np.max(np.abs(ej))
        return cls(fit, rmse, worst, n)

    def to_dict(self) -> dict:
        return {j: {'fit_pct': _f(self.fit[i]), 'rmse': _f(self.rmse[i]), 'worst': _f(self.worst[i]),
                    'samples': int(self.n[i])} for i, j in enumerate(JOINT_NAMES)}


def _f(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


@dataclass
class Evaluation:
    """Scores of one model on some segments.

    Attributes:
        free_run: Free-run joint-position scores [rad].
        one_step: One-step velocity scores [rad/s].
        traces: Per segment (name, t (N,), measured q (N, 4), simulated q (N, 4)) for plots.
    """

    free_run: Metrics
    one_step: Metrics
    traces: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)


def evaluate(model: ValveModel, data: SegmentSet | Dataset) -> Evaluation:
    """Free-run and one-step scores of ``model`` on ``data``: a ``SegmentSet``, or a ``Dataset`` (its held-out
    episodes, ``Dataset.view('heldout')``). Free runs stop a joint at the data's joint limits."""
    data = as_view(data, 'heldout')
    sims = [free_run(model, s, data.limits) for s in data.segments]
    free = Metrics.of([s.q for s in data.segments], sims)
    one = Metrics.of([data.y], [data.predict(model)], [data.w])
    traces = [(s.name, s.t - s.t[0], s.q, q) for s, q in zip(data.segments, sims)]
    return Evaluation(free, one, traces)


@dataclass
class Comparison:
    """Several models on the same held-out segments.

    Attributes:
        fits: Per model the ``FitOutcome`` (fitted on the fit set, or used as given).
        evals: Per model its ``Evaluation`` on the held-out set.
        data: ``Dataset.summary()`` of the data.
    """

    fits: list[FitOutcome]
    evals: list[Evaluation]
    data: dict

    @property
    def names(self) -> list[str]:
        return [f.spec for f in self.fits]

    def to_dict(self) -> dict:
        return {'data': self.data, 'models': [
            {'model': f.spec, 'fitted': f.fitted, 'fit_seconds': f.seconds, 'notes': f.notes,
             'params': f.model.params(), 'free_run': e.free_run.to_dict(), 'one_step': e.one_step.to_dict()}
            for f, e in zip(self.fits, self.evals)]}

    def format(self) -> str:
        """Text table: one row per model, per joint fit %, RMSE and worst error, free run and one step."""
        d = self.data
        lines = [f'held-out: {d["heldout"]["segments"]} segments, {d["heldout"]["samples"]} samples '
                 f'({", ".join(d["heldout"]["names"][:6])}{" ..." if len(d["heldout"]["names"]) > 6 else ""}); '
                 f'fit: {d["fit"]["segments"]} segments, {d["fit"]["samples"]} samples']
        width = max([len(n) for n in self.names] + [5])
        for title, attr, unit, fmt in (('free-run joint position', 'free_run', 'rad', '{:7.4f}'),
                                       ('one-step velocity', 'one_step', 'rad/s', '{:7.4f}')):
            lines.append('')
            lines.append(f'{title}: fit [%] / RMSE [{unit}] / worst [{unit}]')
            head = ' ' * width + ' | ' + ' | '.join(f'{j:^23s}' for j in JOINT_NAMES)
            lines.append(head)
            lines.append(' ' * width + ' | ' + ' | '.join(f'{"fit%":>7s} {"RMSE":>7s} {"worst":>7s}'
                                                             for _ in JOINT_NAMES))
            for f, e in zip(self.fits, self.evals):
                m = getattr(e, attr)
                cells = [f'{m.fit[j]:7.1f} {fmt.format(m.rmse[j])} {fmt.format(m.worst[j])}' for j in range(4)]
                lines.append(f'{f.spec:<{width}s} | ' + ' | '.join(cells))
        notes = [(f.spec, n) for f in self.fits for n in f.notes]
        if notes:
            lines.append('')
            lines += [f'note ({s}): {n}' for s, n in notes]
        return '\n'.join(lines)


def compare(ds: Dataset, specs: Sequence[str | ModelSpec | ValveModel], refit: bool = False,
            polish: bool = POLISH) -> Comparison:
    """Fit each spec on the fit episodes (a plant/YAML is used as given unless ``refit``; ``polish``: see
    ``exact.workbench.fitting``) and score them all on the held-out episodes."""
    if not specs:
        raise ValueError('compare: give at least one model')
    fits = [fit_model(s, ds.view('fit'), refit=refit, polish=polish) for s in specs]
    evals = [evaluate(f.model, ds.view('heldout')) for f in fits]
    return Comparison(fits, evals, ds.summary())
