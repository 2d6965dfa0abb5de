"""Stale-input handling and action sanitising at every boundary, plus random and adversarial streams."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exact.constants import NEUTRAL
from exact.control.guard import GuardConfig, InputGuard, safe_action

CFG = GuardConfig(max_age={'joints': 0.25, 'camera': 0.5}, max_future=0.05)


def test_never_received_is_stale():
    g = InputGuard(CFG)
    c = g.check(10.0)
    assert not c.fresh and set(c.stale) == {'joints', 'camera'} and math.isinf(c.ages['joints'])
    assert 'never received' in c.describe()


@pytest.mark.parametrize('age, fresh', [(0.0, True), (0.25, True), (0.25 + 1e-9, False), (0.2499999, True),
                                        (-0.05, True), (-0.05 - 1e-9, False), (3.0, False)])
def test_joint_age_boundaries(age, fresh):
    g = InputGuard(CFG)
    now = 100.0
    g.update('camera', now)
    g.update('joints', now - age)
    assert g.check(now).fresh is fresh


def test_older_stamp_does_not_refresh_and_nan_ignored():
    g = InputGuard(CFG)
    g.update('joints', 10.0)
    g.update('camera', 10.0)
    g.update('joints', 9.0)  # reordered: ignored
    g.update('joints', float('nan'))
    assert g.check(10.2).fresh
    assert not g.check(10.26).fresh
    with pytest.raises(KeyError, match='unknown input'):
        g.update('lidar', 1.0)


def test_config_checks():
    with pytest.raises(ValueError, match='max_age.joints'):
        GuardConfig(max_age={'joints': 0.0})
    with pytest.raises(ValueError, match='name at least one'):
        GuardConfig(max_age={})


def test_safe_action_valve():
    out, f = safe_action(np.array([8190.4, -5.0, 20000.0, 100.0]), 'valve', True)
    assert out.tolist() == [8190, 0, 16380, 100] and f.clamped and not f.held
    out, f = safe_action(np.array([9000.0, np.nan, 1.0, 2.0]), 'valve', True)
    assert out.tolist() == [NEUTRAL] * 4 and f.held and f.non_finite
    out, f = safe_action(np.array([9000.0, 9000.0, 9000.0, 9000.0]), 'valve', False)
    assert out.tolist() == [NEUTRAL] * 4 and f.held
    out, f = safe_action(None, 'valve', True)
    assert out.tolist() == [NEUTRAL] * 4 and f.held


def test_safe_action_joint():
    q = np.array([0.1, 0.2, 1.0, 0.5])
    lo, hi = np.array([-3.0, -1.05, 0.68, -0.96]), np.array([3.0, 0.79, 2.76, 2.19])
    out, f = safe_action(np.array([0.3, 2.0, 0.0, 0.4]), 'joint', True, q, lo, hi)
    np.testing.assert_array_equal(out, [0.3, 0.79, 0.68, 0.4])
    assert f.clamped
    out, f = safe_action(np.array([0.3, 0.2, 1.0, np.inf]), 'joint', True, q, lo, hi)
    np.testing.assert_array_equal(out, q)
    assert f.held and f.non_finite
    out, f = safe_action(np.array([0.3, 0.2, 1.0, 0.4]), 'joint', False, q, lo, hi)
    np.testing.assert_array_equal(out, q)
    with pytest.raises(ValueError, match='hold position'):
        safe_action(np.zeros(4), 'joint', True, None)


def test_random_adversarial_streams():
    """30,000 random input/action events: the output is always valid and never the policy's when stale."""
    rng = np.random.default_rng(0)
    g = InputGuard(CFG)
    last = {'joints': -math.inf, 'camera': -math.inf}
    now = 0.0
    specials = np.array([np.nan, np.inf, -np.inf, -1e9, 1e9, 0.0, 16380.0, 16381.0, -1.0, 8190.0])
    for _ in range(30_000):
        now += rng.choice([0.0, 0.01, 0.1, 0.3, 1.0], p=[0.1, 0.4, 0.4, 0.07, 0.03])
        for name in ('joints', 'camera'):
            if rng.random() < 0.6:
                stamp = now - rng.choice([0.0, 0.05, 0.3, 0.6, -0.1, 5.0])
                g.update(name, stamp)
                last[name] = max(last[name], stamp)
        c = g.check(now)
        expect_fresh = all(-0.05 <= now - last[n] <= CFG.max_age[n] for n in last)
        assert c.fresh == expect_fresh
        action = np.where(rng.random(4) < 0.1, rng.choice(specials, 4), rng.uniform(-3000, 20000, 4))
        out, f = safe_action(action, 'valve', c.fresh)
        assert np.all((out >= 0) & (out <= 16380)) and np.all(out == np.rint(out))
        if not c.fresh or not np.all(np.isfinite(action)):
            assert f.held and np.all(out == NEUTRAL)
