"""Signal metrics of the policy evaluation: action and trajectory errors, spectra, and the error above 1 Hz.

Numpy and scipy only. Signals are sampled at the control rate (10 Hz, ``SAMPLE_RATE_HZ``), time on axis 0,
one column per joint: (T, 4).

The errors above 1 Hz (the paper's unsolved "high-frequency components" of the valve commands):

- ``hf_spectral_error`` (the headline number): on Welch power spectra (Hann, 6.4 s segments, linear detrend),
  ``sum_{f > 1 Hz} |P_pred - P_demo| / sum_{f > 1 Hz} P_demo`` per joint. Phase-insensitive: does the policy
  command the fast components the demonstrator commanded? 0: the same spectrum above 1 Hz; 1: no fast content
  at all (a smooth prediction); > 1: more or other fast content. It also compares signals that are not aligned
  in time (closed-loop commands against the demonstrations).
- ``hf_power_ratio``: ``sum_{f > 1 Hz} P_pred / sum_{f > 1 Hz} P_demo``: < 1 too smooth, > 1 too jittery.
- ``hf_tracking_error``: phase-sensitive, time-aligned: ``rms(highpass(pred - demo)) / rms(highpass(demo))``
  per joint. 0: the fast components are reproduced exactly, in phase; 1: as wrong as a prediction without any
  fast component (a perfectly smooth prediction scores exactly 1); > 1: fast components out of phase or not in
  the demonstration. Under timing uncertainty the averaged, smooth prediction minimises it (it is a mean-square
  criterion), so it rewards exactly the smoothing the spectral error exposes; read the two together. NaN where
  the demonstration has no energy above 1 Hz (``hf_rmse``, the absolute value, is still given).
- ``highpass(x)``: the part of x above ``HF_CUTOFF_HZ`` (1 Hz): an 8th-order Butterworth high-pass run forward
  and backward (``scipy.signal.sosfiltfilt``: zero phase, power gain 0.003 at 0.7 Hz, 0.5 at 1 Hz, 0.99 at
  1.3 Hz, 1 above), the ends extended by odd reflection. The first and last ``EDGE_S`` (1 s) of the filtered
  signal carry the filter's start-up transient and are left out of the RMS.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import scipy.signal

from exact.constants import CONTROL_PERIOD_S

#: Sampling rate of actions and joints [Hz].
SAMPLE_RATE_HZ: float = 1.0 / CONTROL_PERIOD_S
#: Frequency above which components count as "high-frequency" [Hz].
HF_CUTOFF_HZ: float = 1.0
#: Order of the Butterworth high-pass (applied twice: forward and backward).
HF_FILTER_ORDER: int = 8
#: Time left out of the high-pass RMS at each end of a signal [s] (filter transients).
EDGE_S: float = 1.0
#: Welch segment length [samples] (6.4 s at 10 Hz: 0.16 Hz resolution); shorter signals use their length.
WELCH_SEGMENT: int = 64


def _as_2d(x: np.ndarray, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f'{name}: expected a (T, dim) signal with T >= 2, got shape {x.shape}')
    if not np.all(np.isfinite(x)):
        raise ValueError(f'{name}: non-finite values')
    return x


def _pair(pred: np.ndarray, demo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pred, demo = _as_2d(pred, 'pred'), _as_2d(demo, 'demo')
    if pred.shape != demo.shape:
        raise ValueError(f'pred {pred.shape} and demo {demo.shape} differ in shape')
    return pred, demo


def highpass(x: np.ndarray, cutoff: float = HF_CUTOFF_HZ, fs: float = SAMPLE_RATE_HZ) -> np.ndarray:
    """Component of ``x`` (T, ...) above ``cutoff`` [Hz] along axis 0 (zero-phase Butterworth; module doc)."""
    x = np.asarray(x, dtype=np.float64)
    sos = scipy.signal.butter(HF_FILTER_ORDER, cutoff, 'highpass', fs=fs, output='sos')
    padlen = min(3 * (2 * len(sos) + 1), x.shape[0] - 1)
    return scipy.signal.sosfiltfilt(sos, x, axis=0, padtype='odd', padlen=padlen)


def _inner(x: np.ndarray, fs: float) -> np.ndarray:
    """``x`` without ``EDGE_S`` at each end (at most a quarter of it each)."""
    edge = min(int(round(EDGE_S * fs)), x.shape[0] // 4)
    return x[edge:x.shape[0] - edge]


def _rms(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=0))


def hf_tracking_error(pred: np.ndarray, demo: np.ndarray, cutoff: float = HF_CUTOFF_HZ,
             fs: float = SAMPLE_RATE_HZ) -> dict[str, np.ndarray]:
    """Error of ``pred`` against ``demo`` (both (T, dim), time-aligned) above ``cutoff``.

    Returns per dimension: 'hf_tracking_error' (relative, NaN where the demonstration has no energy above the cutoff),
    'hf_rmse' (absolute, data units), 'demo_hf_rms' and 'pred_hf_rms' (RMS of each signal above the cutoff).
    """
    pred, demo = _pair(pred, demo)
    diff = _rms(_inner(highpass(pred - demo, cutoff, fs), fs))
    ref = _rms(_inner(highpass(demo, cutoff, fs), fs))
    scale = _rms(demo - demo.mean(axis=0))
    with np.errstate(divide='ignore', invalid='ignore'):
        rel = np.where(ref > 1e-9 * np.maximum(scale, 1e-12), diff / ref, np.nan)
    pred_rms = _rms(_inner(highpass(pred, cutoff, fs), fs))
    return {'hf_tracking_error': rel, 'hf_rmse': diff, 'demo_hf_rms': ref, 'pred_hf_rms': pred_rms}


def psd(x: np.ndarray, fs: float = SAMPLE_RATE_HZ, segment: int = WELCH_SEGMENT) -> tuple[np.ndarray, np.ndarray]:
    """Welch power spectral density of ``x`` (T, dim): (frequencies (F,) [Hz], psd (F, dim) [unit^2/Hz]).

    Hann window, segments of ``min(segment, T)`` samples with 50 % overlap, linear detrend per segment.
    """
    x = _as_2d(x, 'x')
    n = min(int(segment), x.shape[0])
    freqs, p = scipy.signal.welch(x, fs=fs, nperseg=n, noverlap=n // 2, detrend='linear', axis=0)
    return freqs, p


def mean_psd(signals: Sequence[np.ndarray], fs: float = SAMPLE_RATE_HZ,
             segment: int = WELCH_SEGMENT) -> tuple[np.ndarray, np.ndarray]:
    """Average Welch PSD of several signals (episodes), each weighted by its length; one common segment length."""
    if not signals:
        raise ValueError('mean_psd: no signals')
    arrays = [_as_2d(s, f'signals[{i}]') for i, s in enumerate(signals)]
    n = min(int(segment), min(a.shape[0] for a in arrays))
    total = None
    weight = 0
    for a in arrays:
        freqs, p = psd(a, fs, n)
        total = p * len(a) if total is None else total + p * len(a)
        weight += len(a)
    return freqs, total / weight


def psd_metrics(freqs: np.ndarray, p_pred: np.ndarray, p_demo: np.ndarray,
                cutoff: float = HF_CUTOFF_HZ) -> dict[str, np.ndarray]:
    """'hf_spectral_error' and 'hf_power_ratio' per dimension from two PSDs on the same grid (see the module doc)."""
    p_pred, p_demo = np.asarray(p_pred, dtype=np.float64), np.asarray(p_demo, dtype=np.float64)
    if p_pred.shape != p_demo.shape or p_pred.shape[0] != len(freqs):
        raise ValueError(f'psd_metrics: shapes {p_pred.shape}, {p_demo.shape} and {len(freqs)} frequencies differ')
    high = np.asarray(freqs) > cutoff
    demo_power = p_demo[high].sum(axis=0)
    with np.errstate(divide='ignore', invalid='ignore'):
        ok = demo_power > 0
        err = np.where(ok, np.abs(p_pred[high] - p_demo[high]).sum(axis=0) / demo_power, np.nan)
        ratio = np.where(ok, p_pred[high].sum(axis=0) / demo_power, np.nan)
    return {'hf_spectral_error': err, 'hf_power_ratio': ratio}


def action_errors(pred: np.ndarray, demo: np.ndarray, scale: np.ndarray | None = None) -> dict[str, np.ndarray | float]:
    """Per-dimension 'l1' (mean |pred - demo|) and 'rmse' in data units; with ``scale`` (the normaliser's std)
    also 'l1_normalised', the mean over dimensions of l1 / scale (the unit of the training L1)."""
    pred, demo = _pair(pred, demo)
    err = pred - demo
    out: dict[str, np.ndarray | float] = {'l1': np.mean(np.abs(err), axis=0), 'rmse': _rms(err)}
    if scale is not None:
        out['l1_normalised'] = float(np.mean(out['l1'] / np.asarray(scale, dtype=np.float64)))
    return out


def normalized_l1(pred: np.ndarray, demo: np.ndarray, normalizer) -> float:
    """Mean |pred - demo| in the unit of the training L1: both (T, A) sequences normalised as the trainer does
    (``Normalizer.normalize_action``: the effective lever past the dead zone where the checkpoint learned that,
    then standardised). Two commands inside a valve's dead zone differ by 0 here, as they do for the machine."""
    pred, demo = _pair(pred, demo)
    return float(np.mean(np.abs(normalizer.normalize_action(pred) - normalizer.normalize_action(demo))))


def signal_metrics(pred: np.ndarray, demo: np.ndarray, scale: np.ndarray | None = None,
                   fs: float = SAMPLE_RATE_HZ) -> dict[str, np.ndarray | float]:
    """All time-aligned metrics of a predicted vs demonstrated action sequence (T, dim) in one mapping."""
    out: dict[str, np.ndarray | float] = dict(action_errors(pred, demo, scale))
    out.update(hf_tracking_error(pred, demo, fs=fs))
    freqs, p_pred = psd(pred, fs)
    _, p_demo = psd(demo, fs)
    out.update(psd_metrics(freqs, p_pred, p_demo))
    return out


def nanmean(values: np.ndarray | Sequence[float]) -> float:
    """Mean over the finite values (NaN if there are none), without numpy's empty-slice warning."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate (NaN, NaN for n = 0)."""
    if n <= 0:
        return math.nan, math.nan
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def percentiles_ms(seconds: Sequence[float]) -> dict[str, float]:
    """p50 / p99 / max of durations [s] in milliseconds (NaN when empty)."""
    s = np.asarray(seconds, dtype=np.float64)
    if s.size == 0:
        return {'p50_ms': math.nan, 'p99_ms': math.nan, 'max_ms': math.nan}
    return {'p50_ms': float(1e3 * np.percentile(s, 50)), 'p99_ms': float(1e3 * np.percentile(s, 99)),
            'max_ms': float(1e3 * s.max())}


__all__ = ['EDGE_S', 'HF_CUTOFF_HZ', 'HF_FILTER_ORDER', 'SAMPLE_RATE_HZ', 'WELCH_SEGMENT', 'action_errors',
           'hf_tracking_error', 'highpass', 'mean_psd', 'nanmean', 'percentiles_ms', 'psd', 'psd_metrics',
           'signal_metrics', 'wilson_interval']
