"""exact.hydraulics YAML form: exact round trips and errors that name the file and the key."""

import numpy as np
import pytest
import yaml

from exact.config import ConfigError
from exact.hydraulics import EFFECTS, load_model, load_plant, model_from_dict, plant_path, save_model

BASE = """
base:
  joints:
    swing: {a: -2.8227e-6, b: 2.3118e-2}
    boom: {a: 1.3736e-6, b: -1.1250e-2}
    stick: {a: -2.4656e-6, b: 2.0193e-2}
    bucket: {a: 5.8151e-6, b: -4.7625e-2}
"""

EVERY_EFFECT = BASE + """
name: every
description: one of each
dt: 0.1
payload_unit: kg
effects:
  - {type: delay, joints: {all: {delay_s: 0.2}, swing: {delay_s: 0.4}}}
  - {type: slew, joints: {boom: {max_rate: 1.5}}}
  - {type: lag, name: spool, joints: {all: {tau_s: 0.12}}}
  - {type: dead_zone, joints: {stick: {width: 0.17}, bucket: {width: 0.23}}}
  - {type: saturation, options: {shape: tanh}, joints: {all: {max_speed: 0.37}}}
  - {type: asymmetry, joints: {boom: {gain_pos: 0.7}}}
  - {type: payload, joints: {boom: {k_pos: 0.0001, k_neg: -2.5e-5}}}
  - {type: geometry, joints: {boom: {c1: 0.1, s1: -0.05, c2: 0.02, s2: 0.01}}}
  - {type: flow_sharing, params: {pump_lpm: 431.5}, joints: {boom: {lpm_per_rad_s: 700}, stick: {lpm_per_rad_s: 420}}}
  - {type: noise, options: {seed: 3}, joints: {all: {std: 0.0013}}}
"""


def write(tmp_path, text, name='m.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_shipped_plants_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    valve = rng.uniform(0, 16380, (200, 4))
    q = rng.uniform(-1, 1, (200, 4))
    for name in ('paper_linear', 'realistic'):
        model = load_model(plant_path(name))
        save_model(model, tmp_path / f'{name}.yaml')
        again = load_model(tmp_path / f'{name}.yaml')
        assert again == model and again.params() == model.params()
        np.testing.assert_array_equal(again.predict_velocity(valve, q, 0.5), model.predict_velocity(valve, q, 0.5))
        save_model(again, tmp_path / 'twice.yaml')
        assert (tmp_path / 'twice.yaml').read_text() == (tmp_path / f'{name}.yaml').read_text()


def test_every_effect_round_trip_exact(tmp_path):
    model = load_model(write(tmp_path, EVERY_EFFECT))
    builtin = {'delay', 'slew', 'lag', 'dead_zone', 'saturation', 'asymmetry', 'payload', 'geometry', 'flow_sharing',
               'noise'}
    assert {type(e).type_name for e in model.effects} == builtin and builtin <= set(EFFECTS)
    assert model.payload_unit == 'kg' and model.effect('spool').get('tau_s', 'bucket') == 0.12
    # values that are not short decimals survive exactly
    model.set_params({'base.boom.a': 1.3736e-6 * (1 + 1e-13), 'spool.boom.tau_s': 0.1 / 3})
    save_model(model, tmp_path / 'out.yaml')
    again = load_model(tmp_path / 'out.yaml')
    assert again == model
    assert again.params()['spool.boom.tau_s'] == 0.1 / 3
    assert again.effect('saturation').options.shape == 'tanh' and again.effect('noise').options.seed == 3
    rng = np.random.default_rng(1)
    valve, q = rng.uniform(0, 16380, (100, 4)), rng.uniform(-1, 1, (100, 4))
    np.testing.assert_array_equal(again.predict_velocity(valve, q, 300.0), model.predict_velocity(valve, q, 300.0))
    np.testing.assert_array_equal(again.measure(q), model.measure(q))


@pytest.mark.parametrize('effects, match', [
    ('[{type: dead_zon, joints: {boom: {width: 0.1}}}]', r"effects\[0\]\.type: unknown effect 'dead_zon'"),
    ('[{type: dead_zone, joints: {boom: {widht: 0.1}}}]', r"effects\[0\]\.joints\.boom: unknown parameter.*'widht'"),
    ('[{type: dead_zone, joints: {arm: {width: 0.1}}}]', r"effects\[0\]\.joints: unknown joint.*'arm'"),
    ('[{type: dead_zone, joints: {boom: {width: 0.95}}}]', r'effects\[0\]\.joints\.boom\.width: 0.95 outside'),
    ('[{type: dead_zone, joints: {boom: {width: 1e-1}}}]', r'effects\[0\]\.joints\.boom\.width: .*write 1.0e-6'),
    ('[{type: dead_zone, joints: {boom: {width: 0.1}}, gain: 2}]', r"effects\[0\]: unknown key\(s\) \['gain'\]"),
    ('[{type: dead_zone}]', r'effects\[0\]\.joints: missing'),
    ('[{type: flow_sharing, joints: {boom: {}}}]', r"effects\[0\]\.joints\.boom: missing required parameter "
                                                  r"'lpm_per_rad_s'"),
    ('[{type: flow_sharing, params: {pump: 3}, joints: {boom: {lpm_per_rad_s: 1}}}]',
     r"effects\[0\]\.params: unknown parameter\(s\) \['pump'\]"),
    ('[{type: saturation, options: {shape: soft}, joints: {boom: {}}}]', r"effects\[0\]\.options.*'soft'"),
    ('[{type: saturation, joints: {boom: {}}}, {type: delay, joints: {boom: {}}}]',
     r'effects\[1\] \(delay\): a command-stage effect cannot follow'),
    ('[{type: delay, joints: {boom: {}}}, {type: delay, joints: {swing: {}}}]', r"effects\[1\]: effect name 'delay'"),
    ('[{type: delay, joints: {boom: {delay_s: 2.5}}}]', r'effects\[0\]\.joints\.boom\.delay_s: 2.5 outside the bounds'),
    ('[{plugin: no_such_module:X, joints: {boom: {}}}]', r"effects\[0\]\.plugin: cannot import module"),
    ('[{plugin: exact.hydraulics:ValveModel, joints: {boom: {}}}]', r'effects\[0\]\.plugin: .* is not an Effect'),
    ('[{type: delay, plugin: a:B, joints: {boom: {}}}]', r"effects\[0\]: give exactly one of 'type'"),
])
def test_errors_name_file_and_key(tmp_path, effects, match):
    path = write(tmp_path, BASE + f'effects: {effects}\n')
    with pytest.raises(ConfigError, match=match) as err:
        load_model(path)
    assert str(err.value).startswith(str(path))


def test_base_and_top_level_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"m.yaml: unknown key\(s\) \['efects'\]"):
        load_model(write(tmp_path, BASE + 'efects: []\n'))
    with pytest.raises(ConfigError, match=r"m.yaml\.base\.joints: the base line needs every joint; missing \['bucket'"):
        load_model(write(tmp_path, BASE.split('    bucket')[0]))
    with pytest.raises(ConfigError, match=r"m.yaml\.base\.options: unit: 'rad' is not one of"):
        load_model(write(tmp_path, BASE.replace('base:', 'base:\n  unit: rad')))
    with pytest.raises(ConfigError, match=r'm.yaml\.base\.joints\.boom: missing required parameter .b.'):
        load_model(write(tmp_path, BASE.replace(', b: -1.1250e-2', '')))
    with pytest.raises(ConfigError, match=r'm.yaml\.dt: must be a number > 0'):
        load_model(write(tmp_path, BASE + 'dt: 0\n'))
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_model(write(tmp_path, 'base: [\n'))
    with pytest.raises(FileNotFoundError, match="no plant 'realistc'.*'realistic'"):
        load_plant('realistc')


def test_defaults_and_dict_form():
    data = yaml.safe_load(BASE)
    model = model_from_dict(data)
    assert model.dt == 0.1 and model.base.options.unit == 'rad_per_step' and model.effects == ()
    out = model.to_dict()
    assert out['base']['unit'] == 'rad_per_step' and out['base']['joints']['stick'] == {'a': -2.4656e-6, 'b': 2.0193e-2}
    assert model_from_dict(out) == model
