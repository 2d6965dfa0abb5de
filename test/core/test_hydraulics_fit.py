"""exact.hydraulics.fit: Eq. 1 recovered from simulated data; the fitting engine; generic parameter fits; delay
sweep; speed."""

import time

import numpy as np
import pytest

from exact.constants import JOINT_NAMES, NEUTRAL
from exact.hydraulics import (
    PAPER_COEFFS,
    DeadZone,
    Delay,
    FitData,
    SpoolLag,
    ValveModel,
    fit_linear,
    fit_params,
    load_plant,
    paper_base,
    rmse,
    sweep_param,
)
from exact.hydraulics.fit import least_squares

A = np.array([PAPER_COEFFS[j][0] for j in PAPER_COEFFS])
B = np.array([PAPER_COEFFS[j][1] for j in PAPER_COEFFS])


def random_valves(n, seed):
    rng = np.random.default_rng(seed)
    seg = rng.integers(3, 15, size=n)
    levels = np.where(rng.random((n, 4)) < 0.2, NEUTRAL, rng.integers(0, 16381, size=(n, 4)))
    return levels[np.repeat(np.arange(n), seg)[:n]].astype(float)


def test_fit_linear_recovers_eq1_from_simulated_measurements():
    model = load_plant('paper_linear')
    valve = random_valves(3000, seed=0)
    q, _ = model.simulate(valve, np.zeros(4))
    noisy = q + np.random.default_rng(1).normal(0.0, 5e-4, q.shape)  # inclinometer noise [rad]
    data = FitData.from_positions(valve, noisy, dt=0.1)
    a, b = fit_linear(data.valve, data.qdot)  # unit rad_per_step, as Eq. 1
    np.testing.assert_allclose(a, A, rtol=0.01)
    np.testing.assert_allclose(b, B, rtol=0.01)
    a_s, b_s = fit_linear(data.valve, data.qdot, unit='rad_per_s')
    np.testing.assert_allclose(a_s, a / 0.1, rtol=1e-12)
    with pytest.raises(ValueError, match="joint 'swing'.*does not vary"):
        fit_linear(np.full((10, 4), 8190.0), np.zeros((10, 4)))


def test_engine_block_jacobian_matches_dense_with_fewer_evaluations_and_stops_at_bounds():
    truth = ValveModel(paper_base('rad_per_s'), [DeadZone({'boom': {'width': 0.0}, 'stick': {'width': 0.2}})])
    valve = random_valves(1200, seed=6)
    qdot = truth.predict_velocity(valve)
    start = truth.copy()
    start.set_params({'dead_zone.boom.width': 0.1, 'dead_zone.stick.width': 0.1})
    start.set_params(truth.get_params('base.*') * 1.2, 'base.*')
    names = start.param_names('*')
    calls = []

    def residual(m):  # (N, 4): one column per joint
        calls.append(1)
        return m.predict_velocity(valve) - qdot

    dense = least_squares(start, names, residual)
    n_dense = len(calls)
    calls.clear()
    block = least_squares(start, names, residual, columns=[JOINT_NAMES.index(n.split('.')[1]) for n in names])
    assert len(calls) < n_dense / 2  # a Jacobian costs 3 evaluations (stick's a, b, width) instead of 10
    for sol in (dense, block):
        assert sol.success and sol.cost < 1e-20
        np.testing.assert_allclose(sol.model.get_params(names), truth.get_params(names), rtol=1e-6, atol=1e-12)
        assert sol.model.params()['dead_zone.boom.width'] == 0.0  # at its lower bound, exactly
    assert start.params()['dead_zone.stick.width'] == 0.1  # the start model is unchanged


def test_fit_params_recovers_base_gains_and_offsets():
    truth = load_plant('paper_linear')
    valve = random_valves(1500, seed=2)
    data = FitData(valve, truth.predict_velocity(valve))
    start = truth.copy()
    start.set_params(truth.get_params('base.*') * np.tile([1.3, 0.7], 4), 'base.*')
    result = fit_params(start, 'base.*', data)
    np.testing.assert_allclose(result.model.get_params('base.*'), truth.get_params('base.*'), rtol=0.01)
    assert result.success and np.all(result.rmse < 1e-4)
    assert start.get_params('base.boom.a')[0] == 1.3 * A[1]  # the start model is unchanged


def test_fit_params_nonlinear_effects_and_delay_sweep():
    truth = ValveModel(paper_base('rad_per_s'), [
        Delay({'all': {'delay_s': 0.2}}),
        SpoolLag({'all': {'tau_s': 0.3}}),
        DeadZone({'boom': {'width': 0.18}, 'stick': {'width': 0.22}}),
    ])
    records = [FitData(v, truth.predict_velocity(v)) for v in (random_valves(800, 3), random_valves(600, 4))]
    start = truth.copy()
    start.set_params({'lag.boom.tau_s': 0.1, 'lag.stick.tau_s': 0.5, 'dead_zone.boom.width': 0.05,
                      'dead_zone.stick.width': 0.4, 'delay.boom.delay_s': 0.0, 'delay.stick.delay_s': 0.5})
    which = ['lag.boom.tau_s', 'lag.stick.tau_s', 'dead_zone.*']
    # a delay is continuous: from a start on the right step it is refined (interpolated between steps)
    near = truth.copy()
    near.set_params({'delay.boom.delay_s': 0.16})
    assert fit_params(near, ['delay.boom.delay_s'], records).values[0] == pytest.approx(0.2, abs=1e-6)
    # a delay alone is confounded with the (wrong) lag: sweep it with the joint's other parameters refitted
    sweep = sweep_param(start, 'delay.boom.delay_s', records, values=[0.0, 0.1, 0.2, 0.3, 0.4],
                        refit=['lag.boom.tau_s', 'dead_zone.boom.width'])
    assert sweep.best_value == pytest.approx(0.2) and np.argmin(sweep.costs) == 2
    start = sweep_param(sweep.model, 'delay.stick.delay_s', records, values=np.arange(6) * 0.1,
                        refit='*.stick.*').model
    assert start.params()['delay.stick.delay_s'] == pytest.approx(0.2)
    result = fit_params(start, which, records)
    np.testing.assert_allclose(result.values, truth.get_params(which), rtol=1e-3)
    assert np.all(rmse(result.model, records) < 1e-5)


def test_fit_data_checks_shapes():
    with pytest.raises(ValueError, match=r'qdot: expected shape \(5, 4\)'):
        FitData(np.full((5, 4), 8190.0), np.zeros((4, 4)))
    with pytest.raises(ValueError, match='qdot: non-finite value at index'):
        FitData(np.full((2, 4), 8190.0), np.array([[0, 0, np.nan, 0], [0, 0, 0, 0]]))
    d = FitData.from_positions(np.full((5, 4), 8190.0), np.arange(20.0).reshape(5, 4) * 0.1, dt=0.1)
    assert d.valve.shape == (4, 4) and np.allclose(d.qdot, 4.0)


def test_predict_velocity_is_fast():
    model = load_plant('realistic')
    valve = random_valves(10000, seed=5)
    payload = np.linspace(0, 1.2, 10000)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        model.predict_velocity(valve, None, payload)
        best = min(best, time.perf_counter() - t0)
    assert best < 0.1  # ~3 ms measured; generous for a shared 2-core machine, catches a per-sample Python loop
