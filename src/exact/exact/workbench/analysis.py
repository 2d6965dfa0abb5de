"""Residual analysis: where a model fails, per joint, and against what.

The residual is the one-step velocity error e = measured - model [rad/s] (``exact.workbench.fitting``),
over all segments. For each joint it is tested against:

- ``command``: the joint's own valve command deviation d = V - 8190 [counts], additive (mean of e per bin
  of d): a dead zone shows as e opposite to the command near neutral, a saturation as e against the motion
  growing with |d|.
- ``direction``: the direction of the modelled motion, as a gain (the measured-to-model velocity ratio
  per direction): direction asymmetry.
- ``angle:<joint>``: each joint's angle, as a gain per angle bin: joint-angle geometry (own angle) or a
  dependence on another joint's pose.
- ``others``: the other joints' commands, sum of |d_k| / 8190 over k != j, as a gain: flow sharing.
- every measured signal of the data by its name (``SegmentSet.signals``), as a gain: ``payload`` (when the bags
  carry it), ``oil_temperature`` and any ``--signal`` (pressures, engine speed), and ``time``, the time since the
  start of the recording: drift (warm-up, wear).

A test bins the variable into up to 10 quantile bins and fits a mean (additive) or a gain (per-bin
regression of e on the modelled velocity, beyond one common gain) per bin; ``r2`` is the share of the
residual's power those bins explain and ``p`` the F-test p-value. A test is significant when p < ``p_max``
and r2 >= ``r2_min``.

Correlations (MATLAB ``resid``): autocorrelation of e and cross-correlation of e with the joint's own
command d over lags -25..25 [steps], with the 99 % confidence band +-2.576 / sqrt(N) of a white residual.
A cross-correlation peak at a positive lag k (command leads residual) means an input delay of about k
steps or missing dynamics. Differencing noisy positions makes e MA(1) with autocorrelation -0.5 at lag 1
even for a perfect model, so lag 1 counts as structure only when positive; lags >= 2 count either way.
A correlation counts as structure when it is larger than ``corr_min`` and outside the 99 % band widened
for the number of lags looked at (Bonferroni over the 2 * lags + 1 lags; the plotted band stays the plain
99 % band), so 50 lags of a white residual do not produce a finding by chance.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from exact.constants import JOINT_NAMES
from exact.hydraulics import FULL, ValveModel
from exact.workbench.data import SegmentSet

Z99 = 2.5758293035489004  # two-sided 99 % normal quantile


@dataclass(frozen=True)
class AnalysisConfig:
    """Thresholds of the residual tests.

    Attributes:
        bins: Number of bins of a variable.
        lags: Largest lag of the correlations [steps].
        p_max: Largest F-test p-value of a significant dependence.
        r2_min: Smallest share of the residual power a significant dependence explains.
        corr_min: Smallest |correlation| that counts as structure (besides being outside the 99 % band).
        min_per_bin: Fewest samples in a bin.
    """

    bins: int = 10
    lags: int = 25
    p_max: float = 1e-3
    r2_min: float = 0.05
    corr_min: float = 0.1
    min_per_bin: int = 10

    def __post_init__(self) -> None:
        if self.bins < 2 or self.lags < 2:
            raise ValueError(f'bins and lags must be >= 2, got {self.bins}, {self.lags}')
        if not (0 < self.p_max < 1 and 0 <= self.r2_min < 1 and 0 <= self.corr_min < 1):
            raise ValueError('p_max in (0, 1), r2_min and corr_min in [0, 1) required')


@dataclass
class ResidualTest:
    """One dependence test of a joint's residual.

    Attributes:
        key: 'command', 'direction', 'angle:<joint>', 'others', or a signal's name ('payload', 'time',
            'oil_temperature', ...).
        label: Readable variable name.
        kind: 'additive' (mean residual per bin [rad/s]) or 'gain' (measured / model velocity per bin [-]).
        r2: Share of the residual power explained by the bins.
        p: F-test p-value.
        significant: p < p_max and r2 >= r2_min.
        centers: Bin centres of the variable.
        values: Per bin the mean residual (additive) or the gain (gain).
        counts: Samples per bin.
        unit: Unit of the variable.
        span: (smallest, largest) value of the variable [its unit].
    """

    key: str
    label: str
    kind: str
    r2: float
    p: float
    significant: bool
    centers: np.ndarray
    values: np.ndarray
    counts: np.ndarray
    unit: str = ''
    span: tuple[float, float] = (0.0, 0.0)

    def to_dict(self) -> dict:
        return {'variable': self.key, 'label': self.label, 'kind': self.kind, 'r2': float(self.r2),
                'p': float(self.p), 'significant': bool(self.significant), 'unit': self.unit,
                'range': [float(self.span[0]), float(self.span[1])],
                'bins': {'centers': self.centers.tolist(), 'values': self.values.tolist(),
                         'counts': self.counts.astype(int).tolist()}}


@dataclass
class Correlation:
    """Normalised correlation over lags with the 99 % band of a white residual.

    Attributes:
        lags: Lags [steps].
        values: Correlation per lag.
        band: Half-width of the 99 % confidence band.
        peak_lag: Lag of the largest |value| (auto: over lags >= 1).
        peak: Value there.
        significant: Lags whose value counts as structure (see the module docstring).
    """

    lags: np.ndarray
    values: np.ndarray
    band: float
    peak_lag: int
    peak: float
    significant: list[int] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {'lags': self.lags.astype(int).tolist(), 'values': self.values.tolist(), 'band': float(self.band),
                'peak_lag': int(self.peak_lag), 'peak': float(self.peak), 'significant_lags': self.significant}


@dataclass
class JointResidual:
    """Residual analysis of one joint.

    Attributes:
        joint: Joint name.
        rms: RMS residual [rad/s].
        n: Samples used.
        tests: Dependence tests.
        xcorr: Residual-command cross-correlation (lags -L..L).
        acorr: Residual autocorrelation (lags 0..L).
        residual: The residual (M,) [rad/s] (NaN where left out), for plots.
        model_velocity: Modelled velocity (M,) [rad/s], for plots.
        command: The joint's command deviation V - 8190 (M,) [counts], for plots.
    """

    joint: str
    rms: float
    n: int
    tests: list[ResidualTest]
    xcorr: Correlation
    acorr: Correlation
    residual: np.ndarray
    model_velocity: np.ndarray
    command: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def test(self, key: str) -> ResidualTest | None:
        for t in self.tests:
            if t.key == key:
                return t
        return None

    @property
    def structure(self) -> list[str]:
        """Keys of everything significant: tests, 'xcorr' and 'acorr'."""
        keys = [t.key for t in self.tests if t.significant]
        if self.xcorr.significant:
            keys.append('xcorr')
        if self.acorr.significant:
            keys.append('acorr')
        return keys

    def to_dict(self) -> dict:
        return {'rms': float(self.rms), 'samples': int(self.n), 'tests': [t.to_dict() for t in self.tests],
                'xcorr': self.xcorr.to_dict(), 'acorr': self.acorr.to_dict(), 'structure': self.structure}


def _bins(x: np.ndarray, n_bins: int, min_per_bin: int) -> tuple[np.ndarray, int]:
    """Bin index per sample (quantile bins, merged where values repeat) and the number of bins."""
    n_bins = max(1, min(n_bins, len(x) // max(min_per_bin, 1)))
    values, inverse = np.unique(x, return_inverse=True)
    if len(values) <= n_bins:  # a discrete variable: one bin per value
        return inverse.reshape(-1), len(values)
    edges = np.unique(np.quantile(x, np.linspace(0, 1, n_bins + 1)[1:-1]))
    idx = np.searchsorted(edges, x, side='right')
    used, idx = np.unique(idx, return_inverse=True)
    return idx, len(used)


def binned_test(key: str, label: str, kind: str, x: np.ndarray, e: np.ndarray, v: np.ndarray,
                cfg: AnalysisConfig, unit: str = '') -> ResidualTest:
    """Dependence of residual ``e`` on variable ``x``: additive means or gains (on model velocity ``v``)."""
    n = len(e)
    span = (float(x.min()), float(x.max())) if n else (0.0, 0.0)
    empty = ResidualTest(key, label, kind, 0.0, 1.0, False, np.zeros(0), np.zeros(0), np.zeros(0), unit, span)
    if n < 2 * cfg.min_per_bin or np.ptp(x) == 0:
        return empty
    idx, nb = _bins(x, cfg.bins, cfg.min_per_bin)
    if nb < 2:
        return empty
    counts = np.bincount(idx, minlength=nb).astype(float)
    centers = np.bincount(idx, weights=x, minlength=nb) / np.maximum(counts, 1)
    power = float(np.sum(e ** 2))
    if power <= 0:
        return empty
    if kind == 'additive':
        rss0 = float(np.sum((e - e.mean()) ** 2))
        means = np.bincount(idx, weights=e, minlength=nb) / np.maximum(counts, 1)
        rss1 = float(np.sum((e - means[idx]) ** 2))
        values = means
    else:
        svv = float(np.sum(v * v))
        if svv <= 0:
            return empty
        beta = float(np.sum(e * v)) / svv
        rss0 = float(np.sum((e - beta * v) ** 2))
        sv = np.bincount(idx, weights=v * v, minlength=nb)
        se = np.bincount(idx, weights=e * v, minlength=nb)
        betas = np.where(sv > 0, se / np.maximum(sv, 1e-300), beta)
        rss1 = float(np.sum((e - betas[idx] * v) ** 2))
        values = 1.0 + betas  # measured = (1 + beta) * model
    df1, df2 = nb - 1, n - nb - (1 if kind == 'gain' else 0)
    if rss1 <= 0 or df2 <= 0:
        return empty
    f = ((rss0 - rss1) / df1) / (rss1 / df2)
    p = float(stats.f.sf(f, df1, df2)) if f > 0 else 1.0
    r2 = max(0.0, (rss0 - rss1) / power)
    return ResidualTest(key, label, kind, r2, p, p < cfg.p_max and r2 >= cfg.r2_min, centers, values, counts, unit,
                        span)


def correlations(e: np.ndarray, u: np.ndarray, ok: np.ndarray, starts: np.ndarray, lags: int,
                 cfg: AnalysisConfig) -> tuple[Correlation, Correlation]:
    """(cross-correlation of e with u over -lags..lags, autocorrelation of e over 0..lags), within segments."""
    e = np.where(ok, e - e[ok].mean(), 0.0)
    u = np.where(ok, u - u[ok].mean(), 0.0)
    n = int(ok.sum())
    se, su = np.sqrt(np.sum(e * e)), np.sqrt(np.sum(u * u))
    xl = np.arange(-lags, lags + 1)
    al = np.arange(0, lags + 1)
    xc = np.zeros(len(xl))
    ac = np.zeros(len(al))
    for a, b in zip(starts[:-1], starts[1:]):
        es, us = e[a:b], u[a:b]
        m = len(es)
        for i, k in enumerate(xl):
            if abs(k) >= m:
                continue
            # e[n] * u[n - k]: positive k = command k steps earlier
            xc[i] += np.dot(es[k:], us[:m - k]) if k >= 0 else np.dot(es[:m + k], us[-k:])
        for i, k in enumerate(al):
            if k < m:
                ac[i] += np.dot(es[k:], es[:m - k])
    xc = xc / (se * su) if se > 0 and su > 0 else xc * 0
    ac = ac / (se * se) if se > 0 else ac * 0
    band = Z99 / np.sqrt(max(n, 1))
    # structure: beyond corr_min and beyond a 99 % family-wise band over all lags tested (Bonferroni)
    thr = max(cfg.corr_min, stats.norm.isf(0.005 / (2 * lags + 1)) / np.sqrt(max(n, 1)))
    i = int(np.argmax(np.abs(xc)))
    xsig = [int(k) for k, v in zip(xl, xc) if abs(v) > thr]
    j = 1 + int(np.argmax(np.abs(ac[1:])))
    asig = [int(k) for k, v in zip(al, ac) if k >= 2 and abs(v) > thr or k == 1 and v > thr]
    return (Correlation(xl, xc, band, int(xl[i]), float(xc[i]), xsig),
            Correlation(al, ac, band, int(al[j]), float(ac[j]), asig))


def analyse(model: ValveModel, data: SegmentSet, cfg: AnalysisConfig = AnalysisConfig(),
            joints: Sequence[int] = range(4)) -> list[JointResidual]:
    """Residual analysis of ``model`` on ``data`` for ``joints`` (see the module docstring)."""
    pred = data.predict(model)
    resid = data.y - pred
    d = data.valve - FULL
    out = []
    for j in joints:
        ok = data.w[:, j] > 0
        e, v = resid[ok, j], pred[ok, j]
        tests = [binned_test('command', f'{JOINT_NAMES[j]} command', 'additive', d[ok, j], e, v, cfg, 'counts'),
                 _direction(e, v, cfg)]
        for k in range(4):
            tests.append(binned_test(f'angle:{JOINT_NAMES[k]}', f'{JOINT_NAMES[k]} angle', 'gain', data.q[ok, k], e, v,
                                     cfg, 'rad'))
        others = np.sum(np.abs(np.delete(d[ok], j, axis=1)), axis=1) / FULL
        tests.append(binned_test('others', 'other joints\' commands', 'gain', others, e, v, cfg, 'full deflections'))
        for name in sorted(data.signals, key=lambda n: (n == 'time', n != 'payload', n)):
            tests.append(binned_test(name, name, 'gain', data.signals[name][ok], e, v, cfg, data.units.get(name, '')))
        xc, ac = correlations(resid[:, j], d[:, j], ok, data.starts, cfg.lags, cfg)
        full_e = np.where(ok, resid[:, j], np.nan)
        out.append(JointResidual(JOINT_NAMES[j], float(np.sqrt(np.mean(e ** 2))) if len(e) else 0.0, int(ok.sum()),
                                 tests, xc, ac, full_e, pred[:, j], d[:, j]))
    return out


def _direction(e: np.ndarray, v: np.ndarray, cfg: AnalysisConfig) -> ResidualTest:
    moving = v != 0
    x = np.sign(v)
    t = binned_test('direction', 'direction of motion', 'gain', x[moving], e[moving], v[moving],
                    AnalysisConfig(bins=2, lags=cfg.lags, p_max=cfg.p_max, r2_min=cfg.r2_min, corr_min=cfg.corr_min,
                                   min_per_bin=cfg.min_per_bin), '-')
    return t
