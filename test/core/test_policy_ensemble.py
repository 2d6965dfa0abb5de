"""TemporalEnsembler against an offline reference built from the full table of predictions."""

import numpy as np
import pytest

from exact.policy.execution import TemporalEnsembler


def reference(chunks: np.ndarray, m: float) -> np.ndarray:
    """Offline: chunks (T, K, A), chunk s predicts steps s..s+K-1 -> executed actions (T, A)."""
    steps, k, _ = chunks.shape
    out = []
    for t in range(steps):
        preds = [chunks[s, t - s] for s in range(max(0, t - k + 1), t + 1)]  # oldest first
        w = np.exp(-m * np.arange(len(preds)))
        out.append((w[:, None] * np.array(preds)).sum(0) / w.sum())
    return np.array(out)


def random_chunks(rng, steps=40, k=7, dim=4):
    chunks = rng.normal(size=(steps, k, dim))
    chunks[rng.random(chunks.shape) < 0.3] = 0.0  # genuine zero actions
    chunks[5] = 0.0  # a whole chunk of zeros
    return chunks


@pytest.mark.parametrize('m', [0.0, 0.01, 0.5, -1.0, -0.1])
def test_ensemble_matches_offline_reference(m):
    rng = np.random.default_rng(1)
    chunks = random_chunks(rng)
    ens = TemporalEnsembler(chunks.shape[1], m=m)
    got = np.array([ens.update(c) for c in chunks])
    np.testing.assert_allclose(got, reference(chunks, m), rtol=0, atol=1e-12)
    # and again after reset, with different data
    ens.reset()
    chunks = random_chunks(rng, steps=12)
    np.testing.assert_allclose([ens.update(c) for c in chunks], reference(chunks, m), atol=1e-12)


def test_zero_actions_count_and_oldest_weighs_most():
    ens = TemporalEnsembler(2, m=1.0)
    assert ens.update(np.array([[1.0], [1.0]]))[0] == 1.0
    # step 1 has two predictions: 1 (oldest, weight 1) and 0 (weight e^-1); a dropped zero would give 1
    np.testing.assert_allclose(ens.update(np.array([[0.0], [0.0]])), [1.0 / (1.0 + np.exp(-1.0))])


def test_off_mode_runs_each_chunk_open_loop():
    rng = np.random.default_rng(2)
    k, steps = 5, 17
    chunks = rng.normal(size=(steps, k, 4))
    ens = TemporalEnsembler(k, mode='off')
    queried, actions = [], []
    for t in range(steps):
        q = ens.needs_query()
        queried.append(q)
        actions.append(ens.update(chunks[t] if q else None))
    assert queried == [t % k == 0 for t in range(steps)]
    expected = [chunks[(t // k) * k, t % k] for t in range(steps)]
    np.testing.assert_array_equal(actions, expected)


def test_off_mode_new_chunk_restarts_and_none_needs_a_chunk():
    ens = TemporalEnsembler(3, mode='off')
    with pytest.raises(ValueError, match='new chunk is needed'):
        ens.update(None)
    ens.update(np.full((3, 2), 1.0))
    ens.update(None)
    np.testing.assert_array_equal(ens.update(np.arange(6.0).reshape(3, 2)), [0.0, 1.0])
    ens.reset()
    assert ens.needs_query()


def test_ensemble_mode_always_needs_a_query():
    ens = TemporalEnsembler(4)
    assert ens.needs_query()
    ens.update(np.ones((4, 4)))
    assert ens.needs_query()
    with pytest.raises(ValueError, match='new chunk'):
        ens.update(None)


def test_bad_chunks_and_arguments_are_rejected():
    ens = TemporalEnsembler(4)
    with pytest.raises(ValueError, match=r'shape \(4, dim\)'):
        ens.update(np.ones((3, 4)))
    bad = np.ones((4, 4))
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match='non-finite'):
        ens.update(bad)
    ens.update(np.ones((4, 4)))
    with pytest.raises(ValueError, match='action dim changed'):
        ens.update(np.ones((4, 3)))
    for kwargs in ({'chunk_size': 0}, {'chunk_size': 3, 'm': float('nan')}, {'chunk_size': 30, 'm': -25.0},
                   {'chunk_size': 3, 'mode': 'mean'}):
        with pytest.raises(ValueError):
            TemporalEnsembler(**kwargs)


def test_caller_buffer_reuse_does_not_change_the_ensemble():
    ens = TemporalEnsembler(3, m=0.0, mode='off')
    buf = np.ones((3, 1))
    ens.update(buf)
    buf[:] = 5.0
    assert ens.update(None)[0] == 1.0


def test_ensembler_needs_no_torch():
    import subprocess
    import sys

    code = ('import sys, exact.policy.execution, exact.policy.training.chunks; '
            'assert "torch" not in sys.modules, "torch imported"')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
