"""exact.hydraulics: effects reading measured signals (oil temperature, user inputs); sub-step delays (issue 14)."""

import numpy as np
import pytest

from exact.config import ConfigError
from exact.hydraulics import (
    Delay,
    Effect,
    FitData,
    OilTemperature,
    Param,
    ValveModel,
    fit_params,
    load_model,
    load_plant,
    paper_base,
)


def valves(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    v = np.repeat(rng.uniform(0, 16380, size=(n // 5 + 1, 4)), 5, axis=0)[:n]
    return np.rint(v)


def oil_model(n=(0.3, 0.2, 0.0, -0.1)) -> ValveModel:
    return ValveModel(paper_base(), [OilTemperature({j: {'n': v} for j, v in zip(('swing', 'boom', 'stick',
                                                                                    'bucket'), n)})])


class PumpPressure(Effect):
    """A user effect reading a signal that has no neutral default: speed ~ sqrt(pump pressure / 300 bar)."""

    stage = 'velocity'
    uses_position = False
    inputs = ('pump_pressure',)
    params = (Param('k', 1.0, 0.0, 2.0),)

    def apply(self, x, q, s):
        return x * (s.pump_pressure / 3.0e7) ** (0.5 * self.p.k)


# ------------------------------------------------------------------ oil temperature
def test_oil_temperature_gain_is_the_viscosity_law_and_exactly_neutral_at_the_reference():
    model = oil_model()
    plain = ValveModel(paper_base(), [])
    v = valves(200)
    base = plain.predict_velocity(v)
    temp = np.linspace(15.0, 70.0, 200)
    out = model.predict_velocity(v, signals={'oil_temperature': temp})
    gain = np.exp(np.array([0.3, 0.2, 0.0, -0.1]) * 0.032 * (temp[:, None] - 50.0))
    np.testing.assert_allclose(out, base * gain, rtol=1e-12)
    assert out[0, 0] / base[0, 0] == pytest.approx(np.exp(-0.3 * 0.032 * 35))  # 0.715 of the speed at 15 degC
    # at the reference, and without the signal, bit-identical to the model without the effect
    np.testing.assert_array_equal(model.predict_velocity(v, signals={'oil_temperature': 50.0}), base)
    np.testing.assert_array_equal(model.predict_velocity(v), base)
    assert model.inputs == ('oil_temperature',)


def test_step_batch_and_simulate_agree_with_signals():
    model = ValveModel(paper_base(), [Delay({'boom': {'delay_s': 0.27}}), OilTemperature({'all': {'n': 0.25}})])
    v = valves(120, 1)
    temp = np.linspace(20.0, 60.0, 120)
    batch = model.predict_velocity(v, signals={'oil_temperature': temp})
    model.reset()
    steps = np.array([model.step(v[i], signals={'oil_temperature': temp[i]}) for i in range(120)])
    np.testing.assert_array_equal(steps, batch)
    q, qdot = model.simulate(v, np.zeros(4), signals={'oil_temperature': temp}, vectorised=False)
    np.testing.assert_array_equal(qdot, batch)
    q2, qdot2 = model.simulate(v, np.zeros(4), signals={'oil_temperature': temp})
    np.testing.assert_array_equal(qdot2, batch)


def test_a_missing_or_bad_signal_is_an_error_naming_it():
    model = ValveModel(paper_base(), [PumpPressure({'boom': {}})])
    v = valves(10)
    with pytest.raises(ValueError, match=r"signal 'pump_pressure': effects \['pump_pressure'\] need it"):
        model.predict_velocity(v)
    with pytest.raises(ValueError, match=r'signal pump_pressure: expected shape \(10,\)'):
        model.predict_velocity(v, signals={'pump_pressure': np.ones(9)})
    with pytest.raises(ValueError, match=r'signal pump_pressure: non-finite value nan at index 3'):
        model.predict_velocity(v, signals={'pump_pressure': np.r_[np.ones(3), np.nan, np.ones(6)]})
    with pytest.raises(ValueError, match='not a valid signal name'):
        model.predict_velocity(v, signals={'pump_pressure': 3e7, 'command': 1.0})
    with pytest.raises(ValueError, match='both as the payload argument and in signals'):
        model.predict_velocity(v, 0.0 * v, 1.0, signals={'pump_pressure': 3e7, 'payload': 1.0})
    out = model.predict_velocity(v, signals={'pump_pressure': 3e7 / 4})
    plain = ValveModel(paper_base(), []).predict_velocity(v)
    np.testing.assert_allclose(out[:, 1], 0.5 * plain[:, 1])
    np.testing.assert_array_equal(out[:, [0, 2, 3]], plain[:, [0, 2, 3]])

    class Bad(Effect):
        inputs = 'oil_temperature'  # a string, not a tuple
        params = ()

        def apply(self, x, q, s):
            return x

    with pytest.raises(ConfigError, match='inputs must be a tuple of signal names'):
        Bad(['boom'])


def test_time_is_always_a_signal():
    class Drift(Effect):
        stage = 'velocity'
        uses_position = False
        params = (Param('k', 0.0, -1.0, 1.0),)

        def apply(self, x, q, s):
            return x * (1.0 + self.p.k * s.time)

    model = ValveModel(paper_base(), [Drift({'all': {'k': 0.01}})])
    v = valves(30)
    plain = ValveModel(paper_base(), []).predict_velocity(v)
    np.testing.assert_allclose(model.predict_velocity(v), plain * (1 + 0.01 * 0.1 * np.arange(30))[:, None])
    model.reset()
    model.step(v[0])
    assert model.step(v[1])[0] == pytest.approx(plain[1, 0] * 1.001)  # time since reset: 1 step
    np.testing.assert_allclose(model.predict_velocity(v, signals={'time': 100.0}), plain * 2.0)


def test_oil_temperature_is_fitted_from_a_signal():
    truth = oil_model((0.3, 0.2, 0.35, 0.15))
    recs = []
    for seed in range(3):
        v = valves(400, seed)
        temp = np.linspace(15.0 + 10 * seed, 70.0 - 5 * seed, 400)
        recs.append(FitData(v, truth.predict_velocity(v, signals={'oil_temperature': temp}),
                            signals={'oil_temperature': temp}))
    start = oil_model((0.0, 0.0, 0.0, 0.0))
    fit = fit_params(start, ['oil_temperature.*', 'base.*'], recs)
    np.testing.assert_allclose([fit.model.params()[f'oil_temperature.{j}.n'] for j in ('swing', 'boom', 'stick',
                                                                                         'bucket')],
                               [0.3, 0.2, 0.35, 0.15], rtol=1e-4)


# ------------------------------------------------------------------ sub-step delays
def test_fractional_delay_interpolates_between_steps_and_agrees_step_by_step():
    v = valves(100, 2)
    d = v - 8190.0
    model = ValveModel(paper_base(), [Delay({'all': {'delay_s': 0.0}, 'boom': {'delay_s': 0.12},
                                             'stick': {'delay_s': 0.35}, 'bucket': {'delay_s': 0.3}})])
    # the command stage alone: (1 - f) d[n - k] + f d[n - k - 1]
    x = model.effect('delay').batch(d, None, None)
    np.testing.assert_allclose(x[2:, 1], 0.8 * d[1:-1, 1] + 0.2 * d[:-2, 1], rtol=1e-12)
    np.testing.assert_allclose(x[4:, 2], 0.5 * d[1:-3, 2] + 0.5 * d[:-4, 2], rtol=1e-12)
    np.testing.assert_array_equal(x[3:, 3], d[:-3, 3])  # 0.3 s = 3 whole steps, exactly (not 2.9999...)
    np.testing.assert_array_equal(x[:, 0], d[:, 0])
    assert np.all(x[:1, 1] == 0.0) and np.all(x[:3, 2] == 0.0)
    batch = model.predict_velocity(v)
    model.reset()
    np.testing.assert_array_equal(np.array([model.step(row) for row in v]), batch)


def test_a_plant_file_with_a_sub_step_delay_loads(tmp_path):
    plant = load_plant('paper_linear')
    text = (tmp_path / 'x.yaml')
    d = plant.to_dict()
    d['effects'] = [{'type': 'delay', 'joints': {'boom': {'delay_s': 0.12}}}]
    from exact.config import write_yaml
    write_yaml(text, d)
    model = load_model(text)
    assert model.params()['delay.boom.delay_s'] == 0.12
    model.set_params({'delay.boom.delay_s': 0.37})  # any value in the bounds, no grid check
    assert model.param_grid('delay.boom.delay_s')[:3] == pytest.approx([0.0, 0.1, 0.2])


def test_realistic_plant_is_unchanged_at_its_operating_temperature():
    """The realistic plant has the oil-temperature effect; at 50 degC (or without the signal) it is exactly the
    plant without it, so demonstrations and policies on it are unchanged."""
    plant = load_plant('realistic')
    assert 'oil_temperature' in [e.name for e in plant.effects]
    d = plant.to_dict()
    d['effects'] = [e for e in d['effects'] if e.get('type') != 'oil_temperature']
    from exact.hydraulics import model_from_dict
    without = model_from_dict(d)
    v = valves(300, 4)
    q = np.random.default_rng(0).uniform(-0.5, 0.5, (300, 4))
    pl = np.linspace(0.0, 1.2, 300)
    ref = without.predict_velocity(v, q, pl)
    np.testing.assert_array_equal(plant.predict_velocity(v, q, pl), ref)
    np.testing.assert_array_equal(plant.predict_velocity(v, q, pl, {'oil_temperature': 50.0}), ref)
    cold = plant.predict_velocity(v, q, pl, {'oil_temperature': 15.0})
    moving = np.abs(ref) > 0.05
    ratio = np.abs(cold[moving]) / np.abs(ref[moving])
    assert 0.6 < ratio.min() and np.median(ratio) < 0.85  # tens of percent slower when cold
