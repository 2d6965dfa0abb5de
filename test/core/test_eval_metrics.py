"""Evaluation metrics and executions: the error above 1 Hz on exact synthetic signals, spectra, intervals, and the
execution horizon against ACT's own ensembler (numpy only, fast)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exact.policy.eval import metrics as em
from exact.policy.execution import Execution, HorizonEnsembler, TemporalEnsembler, parse_execution

T = np.arange(300) / em.SAMPLE_RATE_HZ  # 30 s at 10 Hz
AMP = 250.0  # [counts]


def slow_signal() -> np.ndarray:
    """Valve-like commands (T, 4) with content below 1 Hz only (whole cycles of 0.1 .. 0.5 Hz)."""
    return 8190 + np.stack([3000 * np.sin(2 * np.pi * 0.2 * T), 2000 * np.cos(2 * np.pi * 0.1 * T),
                            1500 * np.sin(2 * np.pi * 0.5 * T + 0.3), 800 * np.cos(2 * np.pi * 0.3 * T)], axis=1)


def fast_signal(phase: float = 0.0) -> np.ndarray:
    """3 Hz content (T, 4) of amplitude AMP."""
    return AMP * np.sin(2 * np.pi * 3.0 * T + phase)[:, None] * np.ones((1, 4))


def test_hf_tracking_error_is_zero_for_identical_signals():
    demo = slow_signal() + fast_signal()
    out = em.hf_tracking_error(demo, demo.copy())
    assert np.all(out['hf_tracking_error'] == 0.0) and np.all(out['hf_rmse'] == 0.0)
    assert np.allclose(out['demo_hf_rms'], AMP / math.sqrt(2), rtol=1e-2)


def test_hf_tracking_error_is_one_for_a_smooth_prediction_of_fast_content():
    slow = slow_signal()
    out = em.hf_tracking_error(slow, slow + fast_signal())  # the prediction lacks the demonstration's 3 Hz part
    assert np.allclose(out['hf_tracking_error'], 1.0, atol=0.02)
    assert np.allclose(out['hf_rmse'], AMP / math.sqrt(2), rtol=1e-2)  # RMS of the missing sine


def test_hf_tracking_error_counts_out_of_phase_and_spurious_fast_content():
    slow = slow_signal()
    anti = em.hf_tracking_error(slow + fast_signal(math.pi), slow + fast_signal())
    assert np.allclose(anti['hf_tracking_error'], 2.0, atol=0.04)  # opposite phase: twice the missing amplitude
    tiny = slow + 0.01 * fast_signal()
    spurious = em.hf_tracking_error(slow + fast_signal(), tiny)
    assert np.all(spurious['hf_tracking_error'] > 50)  # 3 Hz content the demonstration (almost) does not have
    assert np.allclose(spurious['hf_rmse'], 0.99 * AMP / math.sqrt(2), rtol=1e-2)


def test_highpass_separates_slow_and_fast_parts():
    slow, fast = slow_signal(), fast_signal()
    inner = slice(10, -10)  # the filter's transients at the ends are not used by the metrics
    leak = np.sqrt(np.mean(em.highpass(slow - slow.mean(axis=0))[inner] ** 2, axis=0))
    assert np.all(leak < 0.01 * AMP)  # 1500-3000 counts of slow motion leave < 2.5 counts RMS
    miss = np.sqrt(np.mean((em.highpass(slow + fast) - fast)[inner] ** 2, axis=0))
    assert np.all(miss < 0.02 * AMP)


def test_psd_metrics_compare_spectra_above_one_hertz():
    slow, demo = slow_signal(), slow_signal() + fast_signal()
    freqs, p_demo = em.psd(demo)
    _, p_slow = em.psd(slow)
    assert freqs[-1] == pytest.approx(5.0) and p_demo.shape == (len(freqs), 4)
    same = em.psd_metrics(freqs, p_demo, p_demo)
    assert np.all(same['hf_spectral_error'] == 0) and np.allclose(same['hf_power_ratio'], 1.0)
    smooth = em.psd_metrics(freqs, p_slow, p_demo)
    assert np.all(smooth['hf_spectral_error'] > 0.95) and np.all(smooth['hf_power_ratio'] < 0.05)
    # phase does not matter to the spectra
    shifted = em.psd_metrics(freqs, em.psd(slow + fast_signal(1.0))[1], p_demo)
    assert np.all(shifted['hf_spectral_error'] < 0.1)


def test_normalised_l1_is_in_the_training_unit_past_the_dead_zone():
    from exact.constants import NEUTRAL
    from exact.policy.normalize import Normalizer

    dz = np.array([0.2, 0.2, 0.2, 0.2])
    norm = Normalizer(np.zeros(4), np.ones(4), np.zeros(4), np.full(4, 0.5), dz)
    demo = np.full((50, 4), float(NEUTRAL))
    inside = demo + 0.15 * NEUTRAL  # 15 % lever: inside the 20 % dead zone, the machine does not move
    assert em.normalized_l1(inside, demo, norm) == pytest.approx(0.0, abs=1e-12)
    assert em.action_errors(inside, demo)['l1'][0] == pytest.approx(0.15 * NEUTRAL)  # counts say otherwise
    past = demo + 0.6 * NEUTRAL  # effective lever (0.6 - 0.2) / 0.8 = 0.5, i.e. 1 std of 0.5
    assert em.normalized_l1(past, demo, norm) == pytest.approx(1.0, rel=1e-3)
    plain = Normalizer(np.zeros(4), np.ones(4), np.zeros(4), np.full(4, 100.0))
    assert em.normalized_l1(demo + 50.0, demo, plain) == pytest.approx(0.5)


def test_action_errors_and_signal_metrics():
    demo = slow_signal()
    pred = demo + np.array([10.0, -20.0, 30.0, 0.0])
    out = em.action_errors(pred, demo, scale=np.array([10.0, 10.0, 10.0, 10.0]))
    assert np.allclose(out['l1'], [10, 20, 30, 0]) and np.allclose(out['rmse'], [10, 20, 30, 0])
    assert out['l1_normalised'] == pytest.approx(1.5)
    full = em.signal_metrics(pred, demo)
    assert np.allclose(full['hf_tracking_error'], 0.0, atol=1e-9)  # a constant offset has nothing above 1 Hz
    with pytest.raises(ValueError, match='differ in shape'):
        em.action_errors(pred[:-1], demo)
    with pytest.raises(ValueError, match='non-finite'):
        em.hf_tracking_error(np.full((10, 4), np.nan), demo[:10])


def test_mean_psd_weights_episodes_by_length_and_intervals():
    a, b = slow_signal()[:100], slow_signal()[:200] + fast_signal()[:200]
    freqs, p = em.mean_psd([a, b])
    _, pa = em.psd(a, segment=64)
    _, pb = em.psd(b, segment=64)
    assert np.allclose(p, (100 * pa + 200 * pb) / 300)
    lo, hi = em.wilson_interval(45, 50)
    assert 0.78 < lo < 0.80 and 0.95 < hi < 0.97
    assert em.wilson_interval(0, 10)[0] == 0.0
    assert math.isnan(em.nanmean([math.nan])) and em.nanmean([1.0, math.nan, 3.0]) == 2.0
    ms = em.percentiles_ms([0.01] * 99 + [0.1])
    assert ms['p50_ms'] == pytest.approx(10.0) and ms['max_ms'] == pytest.approx(100.0)


def _run(ens, chunks: np.ndarray) -> np.ndarray:
    out = []
    for chunk in chunks:
        out.append(ens.update(chunk if ens.needs_query() else None))
    return np.array(out)


@pytest.mark.parametrize('m', [0.0, 0.01, 0.3])
def test_horizon_one_is_act_ensembling_and_horizon_k_is_ensembling_off(m):
    k, steps = 6, 40
    chunks = np.random.default_rng(3).normal(size=(steps, k, 4))
    assert np.allclose(_run(HorizonEnsembler(k, 1, m), chunks), _run(TemporalEnsembler(k, m, 'ensemble'), chunks))
    assert np.allclose(_run(HorizonEnsembler(k, k, m), chunks), _run(TemporalEnsembler(k, m, 'off'), chunks))


def test_horizon_ensembles_the_chunks_of_its_queries():
    k, h = 6, 3
    chunks = np.random.default_rng(4).normal(size=(12, k, 1))
    ens = HorizonEnsembler(k, h, m=0.0)
    actions = _run(ens, chunks)
    # step 4 is predicted by the queries at steps 0 and 3 (plain average with m = 0)
    assert actions[4, 0] == pytest.approx((chunks[0, 4, 0] + chunks[3, 1, 0]) / 2)
    assert actions[1, 0] == pytest.approx(chunks[0, 1, 0])  # only the first query covers step 1
    newest = HorizonEnsembler(k, h, m=-5.0)  # negative m: the newest prediction dominates
    assert _run(newest, chunks)[4, 0] == pytest.approx(chunks[3, 1, 0], abs=0.05)
    with pytest.raises(ValueError, match='a new chunk is needed'):
        HorizonEnsembler(k, h).update(None)
    ens = HorizonEnsembler(k, h)
    ens.update(chunks[0])
    with pytest.raises(ValueError, match='no chunk expected'):
        ens.update(chunks[1])


def test_parse_execution_specs_and_errors():
    ex = parse_execution('horizon:h=10,m=-0.2')
    assert ex == Execution('horizon', m=-0.2, horizon=10) and parse_execution(ex.spec) == ex
    assert ex.slug == 'horizon_h10_mneg0p2'
    assert parse_execution('ensemble:m=0.1').build(30, 0.01, 'off').m == 0.1
    assert parse_execution('config').build(30, 0.01, 'off').mode == 'off'
    assert 'every 10 steps, ensemble 3 chunks' in parse_execution('horizon:h=10').describe(30, 0.01, 'ensemble')
    for bad, match in (('jitter', 'unknown kind'), ('horizon', 'needs h'), ('horizon:h=2.5', 'whole number'),
                       ('off:m=1', 'not valid'), ('ensemble:m=nan', 'finite'), ('horizon:x=1', 'expected'),
                       ('horizon:h=a', 'not a number')):
        with pytest.raises(ValueError, match=match):
            parse_execution(bad)
    with pytest.raises(ValueError, match='exceeds'):
        parse_execution('horizon:h=40').build(30, 0.01, 'ensemble')


def jittered_chunks(demo: np.ndarray, k: int, lag: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Chunks that hold the demonstration's next k actions, each query off by a random -lag .. lag steps."""
    padded = np.vstack([demo, np.repeat(demo[-1:], k + lag + 1, axis=0)])
    out = []
    for s in range(len(demo)):
        idx = np.clip(np.arange(s, s + k) + int(rng.integers(-lag, lag + 1)), 0, len(padded) - 1)
        out.append(padded[idx])
    return out


def test_execution_horizon_lowers_the_spectral_error_of_ensembling():
    """The change proposed against plain ACT (horizon chunk / 3), on chunks that carry lever-pulse content with
    +-2 steps of timing jitter and a smooth error (offset + drift) per query."""
    k = 30
    pulses = np.stack([np.sin(2 * np.pi * f * T + p) for f, p in ((1.3, 0), (1.8, 1), (2.4, 2), (1.6, 3))], axis=1)
    demo = slow_signal() + AMP * pulses * (1 + 0.8 * np.sin(2 * np.pi * 0.07 * T))[:, None]
    ratios = []
    for seed in range(4):
        rng = np.random.default_rng(seed)
        ramp = np.arange(k)[:, None] / k
        chunks = [c + 300 * rng.normal(size=(1, 4)) * (1 + ramp) for c in jittered_chunks(demo, k, 2, rng)]
        act = em.signal_metrics(_run(TemporalEnsembler(k, 0.01), chunks), demo)
        horizon = em.signal_metrics(_run(HorizonEnsembler(k, 10, 0.01), chunks), demo)
        ratios.append(em.nanmean(horizon['hf_spectral_error']) / em.nanmean(act['hf_spectral_error']))
        assert np.all(horizon['hf_power_ratio'] > act['hf_power_ratio'])  # less fast content averaged away
        # the phase-sensitive error prefers the average: the trade-off the report shows side by side
        assert em.nanmean(horizon['hf_tracking_error']) > em.nanmean(act['hf_tracking_error'])
    assert max(ratios) < 1.0 and np.mean(ratios) < 0.95, ratios
