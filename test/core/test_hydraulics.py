"""exact.hydraulics: the Eq. 1 base, every built-in effect, step/batch/simulate agreement, the parameter API."""

import numpy as np
import pytest

from exact.config import ConfigError
from exact.constants import NEUTRAL
from exact.hydraulics import (
    PAPER_COEFFS,
    Asymmetry,
    DeadZone,
    Delay,
    FlowSharing,
    Geometry,
    Payload,
    Saturation,
    SensorNoise,
    SlewLimit,
    SpoolLag,
    ValveModel,
    load_plant,
    paper_base,
)

EQ1 = {'swing': (-2.8227e-6, 2.3118e-2), 'boom': (1.3736e-6, -1.1250e-2),
       'stick': (-2.4656e-6, 2.0193e-2), 'bucket': (5.8151e-6, -4.7625e-2)}
A = np.array([EQ1[j][0] for j in EQ1])
B = np.array([EQ1[j][1] for j in EQ1])


def paper(*effects, unit='rad_per_step', dt=0.1):
    return ValveModel(paper_base(unit), list(effects), dt=dt)


def hold(values, n):
    """n steps of the constant command ``values`` (4,)."""
    return np.tile(np.asarray(values, dtype=float), (n, 1))


def one_joint(j, value, n, other=NEUTRAL):
    v = np.full((n, 4), float(other))
    v[:, j] = value
    return v


def random_valves(n, seed=0):
    """Piecewise-constant random commands with neutral phases, as an operator would give."""
    rng = np.random.default_rng(seed)
    seg = rng.integers(3, 15, size=n)
    levels = np.where(rng.random((n, 4)) < 0.2, NEUTRAL, rng.integers(0, 16381, size=(n, 4)))
    idx = np.repeat(np.arange(n), seg)[:n]
    return levels[idx].astype(float)


# ============================================================================ base (Eq. 1)
def test_paper_coefficients_exact():
    assert PAPER_COEFFS == EQ1
    params = load_plant('paper_linear').params()
    for j, (a, b) in EQ1.items():
        assert params[f'base.{j}.a'] == a and params[f'base.{j}.b'] == b
    assert load_plant('paper_linear').effects == ()


def test_paper_line_values_and_neutral():
    model = load_plant('paper_linear')
    valve = np.array([[0, 0, 0, 0], [16380] * 4, [100, 5000, 12000, 16000], [8189, 8191, 8000, 9000]], float)
    np.testing.assert_allclose(model.predict_velocity(valve), (A * valve + B) / 0.1, rtol=1e-12, atol=0)
    literal = paper(unit='rad_per_s')
    np.testing.assert_array_equal(literal.predict_velocity(valve), A * valve + B)
    for m in (model, literal, load_plant('realistic')):
        assert np.all(m.step([NEUTRAL] * 4) == 0.0)
        assert np.all(m.predict_velocity(hold([NEUTRAL] * 4, 20)) == 0.0)
    # without neutral_hold the published (rounded) coefficients miss zero by < 1e-6
    from exact.hydraulics import BaseOptions, LinearBase
    raw = LinearBase({j: {'a': a, 'b': b} for j, (a, b) in EQ1.items()}, BaseOptions(unit='rad_per_s',
                                                                                    neutral_hold=False))
    v = ValveModel(raw).step([NEUTRAL] * 4)
    assert np.all(np.abs(v) < 1e-6) and np.any(v != 0.0)


def test_unit_scales_by_step():
    valve = hold([16380, 0, 3000, 12000], 3)
    per_step = paper(unit='rad_per_step').predict_velocity(valve)
    per_s = paper(unit='rad_per_s').predict_velocity(valve)
    np.testing.assert_allclose(per_step, per_s / 0.1, rtol=1e-12)
    half = ValveModel(paper_base('rad_per_step', step_s=0.05)).predict_velocity(valve)
    np.testing.assert_allclose(half, per_s / 0.05, rtol=1e-12)
    full = np.abs(paper().predict_velocity(hold([16380] * 4, 1))[0])
    assert np.all((full > 0.1) & (full < 0.5))  # plausible for a 20 t excavator
    assert np.all(np.abs(per_s) < 0.05)  # the literal reading: implausibly slow


# ============================================================================ effects
def test_dead_zone_zero_inside_continuous_outside():
    w = 0.2
    model = paper(DeadZone({'boom': {'width': w}}))
    edge = NEUTRAL * w
    dev = np.array([-edge, -edge + 1, -1, 0, 1, 100, edge - 1, edge])
    v = model.predict_velocity(one_joint(1, NEUTRAL + dev, len(dev)))
    assert np.all(v[:, 1] == 0.0)
    outside = model.predict_velocity(one_joint(1, NEUTRAL + np.array([edge + 1, -edge - 1, NEUTRAL, -NEUTRAL]), 4))
    assert np.all(outside[:, 1] != 0.0) and np.all(np.abs(outside[:2, 1]) < 1e-4)  # continuous at the edge
    plain = paper().predict_velocity(one_joint(1, [16380, 0], 2))
    np.testing.assert_allclose(outside[2:, 1], plain[:, 1], rtol=1e-12)  # full deflection keeps full speed
    # other joints are untouched
    np.testing.assert_array_equal(model.predict_velocity(one_joint(0, 9000, 3))[:, 0],
                                  paper().predict_velocity(one_joint(0, 9000, 3))[:, 0])


def test_delay_shifts_by_whole_steps():
    valve = random_valves(200, seed=1)
    plain = paper().predict_velocity(valve)
    model = paper(Delay({'swing': {'delay_s': 0.3}, 'boom': {'delay_s': 0.1}, 'stick': {}}))
    v = model.predict_velocity(valve)
    for j, k in ((0, 3), (1, 1)):
        np.testing.assert_array_equal(v[k:, j], plain[:-k, j])
        assert np.all(v[:k, j] == 0.0)
    np.testing.assert_array_equal(v[:, 2:], plain[:, 2:])
    assert model.param_names('delay.*') == ['delay.swing.delay_s', 'delay.boom.delay_s', 'delay.stick.delay_s']
    np.testing.assert_allclose(model.param_grid('delay.boom.delay_s'), np.arange(21) * 0.1)
    # between whole steps the delayed command is interpolated (issue 14; test_hydraulics_signals.py has more)
    model.set_params({'delay.boom.delay_s': 0.15})
    v = model.predict_velocity(valve)
    moving = (valve[1:-1, 1] != 8190) & (valve[:-2, 1] != 8190)  # (the line is affine except at exact neutral)
    np.testing.assert_allclose(v[2:, 1][moving], 0.5 * (plain[1:-1, 1] + plain[:-2, 1])[moving], rtol=1e-12)


def test_saturation_bounds_speed():
    valve = random_valves(300, seed=2)
    for shape in ('hard', 'tanh'):
        model = paper(Saturation({'all': {'max_speed': 0.2}, 'bucket': {'max_speed': 0.3}}, options={'shape': shape}))
        v = model.predict_velocity(valve)
        assert np.all(np.abs(v) <= np.array([0.2, 0.2, 0.2, 0.3]))
        assert np.abs(v[:, 3]).max() > 0.25  # bucket reaches 0.48 unsaturated
    slow = paper(Saturation({'all': {'max_speed': 0.2}}))
    small = one_joint(0, 9000, 2)  # 0.023 rad/s: below the bound, unchanged by the hard clip
    np.testing.assert_array_equal(slow.predict_velocity(small), paper().predict_velocity(small))


def test_asymmetry_mirrored_commands():
    model = paper(Asymmetry({'boom': {'gain_pos': 0.8, 'gain_neg': 1.3}}))
    up, down = model.predict_velocity(one_joint(1, [NEUTRAL + 4000, NEUTRAL - 4000], 2))[:, 1]
    assert up > 0 > down
    np.testing.assert_allclose(-down / up, 1.3 / 0.8, rtol=1e-4)  # the line is symmetric within 1e-4


def test_lag_first_order_step_response():
    tau = 0.5
    model = paper(SpoolLag({'bucket': {'tau_s': tau}}))
    v = model.predict_velocity(one_joint(3, 16380, 40))[:, 3]
    final = paper().predict_velocity(one_joint(3, 16380, 1))[0, 3]
    frac = v / final
    assert np.all(np.diff(frac) > 0) and frac[-1] > 0.999
    t = (np.arange(40) + 1) * 0.1  # y[n] is the spool at the end of step n
    t63 = t[np.argmax(frac >= 1 - np.exp(-1) - 1e-9)]
    assert abs(t63 - tau) <= 0.1 + 1e-9
    # exact discretisation of the continuous response (up to Eq. 1's 1e-5 relative offset at neutral)
    np.testing.assert_allclose(frac, 1 - np.exp(-t / tau), rtol=0, atol=2e-5)


def test_slew_limit_ramp():
    model = paper(SlewLimit({'stick': {'max_rate': 2.0}}))  # neutral to full in 0.5 s
    v = model.predict_velocity(one_joint(2, 16380, 8))[:, 2]
    full = paper().predict_velocity(one_joint(2, 16380, 1))[0, 2]
    assert np.all(np.abs(v[:4]) < np.abs(full)) and np.all(v[4:] == full)
    assert np.all(np.diff(np.abs(v[:5])) > 0)


def test_payload_slows_lifting():
    model = paper(Payload({'boom': {'k_pos': 0.2}}))
    valve = one_joint(1, [16380, 0], 2)
    empty = model.predict_velocity(valve, payload=0.0)[:, 1]
    full = model.predict_velocity(valve, payload=1.5)[:, 1]
    np.testing.assert_allclose(full[0], empty[0] * (1 - 0.2 * 1.5), rtol=1e-12)  # lifting: 30 % slower
    assert full[1] == empty[1]  # lowering: k_neg = 0, unchanged
    per_step = model.predict_velocity(hold(valve[0], 3), payload=[0.0, 1.0, 2.0])[:, 1]
    assert per_step[0] > per_step[1] > per_step[2] > 0


def test_geometry_gain_follows_angle():
    model = paper(Geometry({'boom': {'c1': 0.3, 's2': -0.1}}))
    q = np.zeros((5, 4))
    q[:, 1] = np.linspace(-1.0, 1.0, 5)
    valve = one_joint(1, 14000, 5)
    v = model.predict_velocity(valve, q)[:, 1]
    base = paper().predict_velocity(valve)[:, 1]
    np.testing.assert_allclose(v / base, 1 + 0.3 * np.cos(q[:, 1]) - 0.1 * np.sin(2 * q[:, 1]), rtol=1e-12)
    assert np.ptp(v) > 0.01 * abs(base[0])
    with pytest.raises(ValueError, match='positions are required'):
        model.predict_velocity(valve)


def test_flow_sharing_couples_joints():
    fs = FlowSharing({'boom': {'lpm_per_rad_s': 2000.0}, 'stick': {'lpm_per_rad_s': 1500.0}},
                     params={'pump_lpm': 300.0})
    model, plain = paper(fs), paper()
    alone = one_joint(1, 16380, 1)  # boom 0.1125 rad/s * 2000 = 225 L/min < 300
    np.testing.assert_array_equal(model.predict_velocity(alone), plain.predict_velocity(alone))
    both = hold([NEUTRAL, 16380, 16380, NEUTRAL], 1)  # + stick 0.2019 * 1500 = 303: 528 L/min > 300
    vb, vp = model.predict_velocity(both)[0], plain.predict_velocity(both)[0]
    assert abs(vb[1]) < abs(vp[1]) and abs(vb[2]) < abs(vp[2])
    demand = 2000 * abs(vp[1]) + 1500 * abs(vp[2])
    np.testing.assert_allclose(vb[1:3], vp[1:3] * 300 / demand, rtol=1e-12)
    np.testing.assert_allclose(2000 * abs(vb[1]) + 1500 * abs(vb[2]), 300.0, rtol=1e-12)  # pump at capacity
    swing = hold([0, 16380, 16380, NEUTRAL], 1)  # swing is not on this pump
    assert model.predict_velocity(swing)[0, 0] == plain.predict_velocity(swing)[0, 0]


def test_noise_std_seed_and_measurement_only():
    model = paper(SensorNoise({'boom': {'std': 0.01}, 'stick': {'std': 0.002}}, options={'seed': 7}))
    q = np.ones((20000, 4))
    meas = model.measure(q)
    std = (meas - q).std(axis=0)
    np.testing.assert_allclose(std[1:3], [0.01, 0.002], rtol=0.03)
    assert np.all(meas[:, [0, 3]] == 1.0)
    model.reset()
    np.testing.assert_array_equal(np.array([model.measure(row) for row in q[:50]]), meas[:50])  # same sequence
    other = paper(SensorNoise({'boom': {'std': 0.01}}, options={'seed': 8}))
    assert not np.array_equal(other.measure(q[:50])[:, 1], meas[:50, 1])
    valve = random_valves(50, seed=3)
    np.testing.assert_array_equal(model.simulate(valve, np.zeros(4))[0], paper().simulate(valve, np.zeros(4))[0])


# ============================================================================ running the model
def full_model():
    """Every built-in effect, including the position-dependent geometry (forces the step loop in simulate)."""
    return paper(
        Delay({'all': {'delay_s': 0.2}, 'swing': {'delay_s': 0.3}}),
        SlewLimit({'swing': {'max_rate': 3.0}}),
        SpoolLag({'all': {'tau_s': 0.15}}),
        DeadZone({'all': {'width': 0.18}}),
        Saturation({'all': {'max_speed': 0.3}}, options={'shape': 'tanh'}),
        Asymmetry({'boom': {'gain_pos': 0.9, 'gain_neg': 1.1}}),
        Payload({'boom': {'k_pos': 0.1, 'k_neg': -0.05}}),
        Geometry({'boom': {'c1': 0.2}, 'stick': {'s1': -0.1}}),
        FlowSharing({'all': {'lpm_per_rad_s': 900.0}}, params={'pump_lpm': 430.0}),
        SensorNoise({'all': {'std': 0.001}}),
    )


def test_step_equals_batch_exactly():
    rng = np.random.default_rng(4)
    valve = random_valves(400, seed=4)
    q = rng.uniform(-1, 1, (400, 4))
    payload = rng.uniform(0, 1.5, 400)
    for model in (load_plant('realistic'), full_model()):
        batch = model.predict_velocity(valve, q, payload)
        model.reset()
        steps = np.array([model.step(valve[i], q[i], payload[i]) for i in range(len(valve))])
        np.testing.assert_array_equal(steps, batch)
        assert np.abs(batch).max() > 0.1
        model.reset()
        np.testing.assert_array_equal(model.predict_velocity(valve, q, payload), batch)  # batch keeps no state


def test_simulate_still_at_neutral_and_consistent():
    q0 = np.array([0.3, -0.2, 1.1, 0.5])
    for model in (load_plant('paper_linear'), load_plant('realistic'), full_model()):
        q, qdot = model.simulate(hold([NEUTRAL] * 4, 100), q0, payload=1.0)
        assert np.all(q == q0) and np.all(qdot == 0.0)
    model = full_model()
    valve = random_valves(300, seed=5)
    payload = np.linspace(0, 1.2, 300)
    q, qdot = model.simulate(valve, q0, payload)
    np.testing.assert_array_equal(model.predict_velocity(valve, q, payload), qdot)
    np.testing.assert_array_equal(q[1:], q[:-1] + 0.1 * qdot[:-1])
    assert np.abs(q[-1] - q0).max() > 0.1
    real = load_plant('realistic')
    fast = real.simulate(valve, q0, payload)
    slow = real.simulate(valve, q0, payload, vectorised=False)
    np.testing.assert_array_equal(fast[0], slow[0])
    np.testing.assert_array_equal(fast[1], slow[1])
    with pytest.raises(ValueError, match='differs from the model dt'):
        real.simulate(valve, q0, dt=0.05)
    q5, _ = real.with_dt(0.05).simulate(valve[:10], q0, dt=0.05)
    assert q5.shape == (10, 4)


def test_realistic_plant_speeds_plausible():
    model = load_plant('realistic')
    top = {}
    for j in range(4):
        for value in (0, 16380):
            top[(j, value)] = abs(model.predict_velocity(one_joint(j, value, 30))[-1, j])
    for (j, _), speed in top.items():
        lo, hi = (0.25, 1.0) if j == 0 else (0.3, 1.2)
        assert lo <= speed <= hi + 1e-9, (j, speed)
    assert top[(1, 0)] > top[(1, 16380)]  # boom down (negative) faster than boom up
    # the dead zone of the realistic plant: 10 % command gives no motion; realistic delay: nothing for 0.2 s
    assert np.all(model.predict_velocity(hold([NEUTRAL + 819] * 4, 30)) == 0.0)
    assert np.all(model.predict_velocity(hold([16380] * 4, 3))[:2] == 0.0)
    lifting = model.predict_velocity(one_joint(1, 16380, 30), payload=1.2)[-1, 1]
    assert lifting < top[(1, 16380)]


def test_bad_inputs_are_named():
    model = load_plant('realistic')
    with pytest.raises(ValueError, match=r'valve: value nan at index \(2,\)'):
        model.step([8190, 8190, np.nan, 8190])
    with pytest.raises(ValueError, match=r'joint stick'):
        model.predict_velocity(hold([8190, 8190, 16381, 8190], 3))
    with pytest.raises(ValueError, match=r'expected shape \(N, 4\)'):
        model.predict_velocity(np.full((3, 3), 8190.0))
    with pytest.raises(ValueError, match='payload'):
        model.step([8190] * 4, payload=-1.0)
    with pytest.raises(ValueError, match=r'payload: expected shape \(3,\)'):
        model.predict_velocity(hold([8190] * 4, 3), payload=[0.0, 1.0])


# ============================================================================ parameter vector
def test_parameter_vector_interface():
    model = load_plant('realistic')
    names = model.param_names()
    assert names[:2] == ['base.swing.a', 'base.swing.b'] and 'flow_sharing.pump_lpm' in names
    assert 'delay.boom.delay_s' in names  # continuous (interpolated between steps), swept over whole steps first
    assert model.param_spec('delay.boom.delay_s').sweep and not model.param_spec('delay.boom.delay_s').discrete
    x = model.get_params()
    lo, hi = model.param_bounds()
    assert len(x) == len(names) == len(lo) == len(hi) and np.all((lo <= x) & (x <= hi))
    assert model.param_names(['dead_zone.*', 'base.boom.a']) == [
        'base.boom.a', 'dead_zone.swing.width', 'dead_zone.boom.width', 'dead_zone.stick.width',
        'dead_zone.bucket.width']
    other = model.copy()
    other.set_params(np.full(4, 0.05), 'dead_zone.*')
    assert np.all(other.get_params('dead_zone.*') == 0.05) and np.all(model.get_params('dead_zone.*') != 0.05)
    v_small = other.predict_velocity(one_joint(1, NEUTRAL + 0.1 * NEUTRAL, 20))[-1, 1]
    assert v_small > 0  # 10 % command now opens the valve
    other.set_params(x, None)
    assert other == model
    with pytest.raises(KeyError, match='no parameter matches'):
        model.get_params('dead_zone.boom.widht')
    with pytest.raises(ConfigError, match=r'outside the bounds \[0.0, 0.9\]'):
        other.set_params([1.5], 'dead_zone.boom.width')
    assert model.param_spec('saturation.boom.max_speed').unit == 'rad/s'
