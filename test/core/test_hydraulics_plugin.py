"""A user effect in one file (the example of the exact.hydraulics docstring), used by import path and file path."""

import numpy as np

from exact.hydraulics import Effect, Param


class Stiction(Effect):
    """Static friction: a joint commanded slower than ``breakaway`` [rad/s] does not move."""

    stage = 'velocity'
    uses_position = False
    params = (Param('breakaway', 0.02, 0.0, 1.0, unit='rad/s', doc='speed below which the joint sticks'),)

    def apply(self, x, q, payload):
        return np.where(np.abs(x) < self.p.breakaway, 0.0, x)


# ------------------------------------------------------------------ tests (the library is not touched)
YAML = """
dt: 0.1
base:
  unit: rad_per_step
  joints:
    swing: {a: -2.8227e-6, b: 2.3118e-2}
    boom: {a: 1.3736e-6, b: -1.1250e-2}
    stick: {a: -2.4656e-6, b: 2.0193e-2}
    bucket: {a: 5.8151e-6, b: -4.7625e-2}
effects:
  - type: delay
    joints: {boom: {delay_s: 0.2}}
  - plugin: PLUGIN
    joints: {boom: {breakaway: 0.05}}
"""


def _load(tmp_path, plugin):
    from exact.hydraulics import load_model
    path = tmp_path / 'm.yaml'
    path.write_text(YAML.replace('PLUGIN', plugin))
    return load_model(path), path


def _check_acts(model):
    # boom at 0.1 * full deflection: 0.1125 * 0.1 = 0.011 rad/s < 0.05 -> stuck; at full: 0.1125 -> moves
    valve = np.full((8, 4), 8190.0)
    valve[:, 1] = [8190 + 819] * 4 + [16380] * 4
    valve[:, 2] = 8190 + 819  # stick is not listed: slow motion passes
    v = model.predict_velocity(valve)
    assert np.all(v[:6, 1] == 0.0)  # 2 delay steps, then 4 steps below breakaway
    np.testing.assert_allclose(v[6:, 1], (1.3736e-6 * 16380 - 1.1250e-2) / 0.1, rtol=1e-12)
    assert np.all(v[:, 2] < 0) and np.all(np.abs(v[:, 2]) < 0.05)
    model.reset()
    steps = np.array([model.step(row) for row in valve])
    np.testing.assert_array_equal(steps, v)
    q, qdot = model.simulate(valve, np.zeros(4))
    np.testing.assert_array_equal(qdot, v)
    np.testing.assert_array_equal(model.simulate(valve, np.zeros(4), vectorised=False)[0], q)  # via model.copy()
    assert q[-1, 1] == 0.0 + 0.1 * v[6, 1]  # only one moving boom step before the last command


def test_plugin_by_import_path(tmp_path):
    from exact.hydraulics import load_model, save_model
    model, _ = _load(tmp_path, 'test_hydraulics_plugin:Stiction')
    assert type(model.effects[1]).__name__ == 'Stiction'
    assert 'stiction.boom.breakaway' in model.param_names()
    assert model.get_params('stiction.boom.breakaway')[0] == 0.05
    _check_acts(model)
    save_model(model, tmp_path / 'again.yaml')
    assert load_model(tmp_path / 'again.yaml') == model


def test_plugin_by_file_path(tmp_path):
    import shutil
    from pathlib import Path

    from exact.hydraulics import load_model, save_model
    shutil.copy(Path(__file__), tmp_path / 'my_effects.py')
    model, _ = _load(tmp_path, 'my_effects.py:Stiction')
    _check_acts(model)
    model.set_params([0.2], 'stiction.boom.breakaway')  # now full boom (0.11 rad/s) sticks too
    assert np.all(model.predict_velocity(np.full((5, 4), 16380.0))[:, 1] == 0.0)
    (tmp_path / 'sub').mkdir()
    save_model(model, tmp_path / 'sub' / 'm.yaml')  # the plugin path is rewritten relative to the new file
    assert 'plugin: ../my_effects.py:Stiction' in (tmp_path / 'sub' / 'm.yaml').read_text()
    assert load_model(tmp_path / 'sub' / 'm.yaml').get_params('stiction.boom.breakaway')[0] == 0.2


def test_builtin_leak_moves_the_joint_at_neutral_and_round_trips(tmp_path):
    """The library's ``leak`` (the cylinder drift leaky_boom.py's plugin models): a joint moves at its drift at
    neutral and on top of any command; a YAML with it loads back equal."""
    from exact.hydraulics import load_model, save_model

    path = tmp_path / 'leak.yaml'
    path.write_text(YAML.replace('  - plugin: PLUGIN\n    joints: {boom: {breakaway: 0.05}}\n',
                                 '  - type: leak\n    joints: {boom: {drift: -0.004}, stick: {drift: 0.003}}\n'))
    model = load_model(path)
    neutral = np.full((30, 4), 8190.0)
    v = model.predict_velocity(neutral)
    np.testing.assert_allclose(v[:, 1], -0.004)  # rad/s, whatever the base line's unit
    np.testing.assert_allclose(v[:, 2], 0.003)
    assert np.all(v[:, [0, 3]] == 0.0)
    moving = neutral.copy()
    moving[:, 1] = 8190 + 4000
    no_leak = load_model(path)
    no_leak.set_params({'leak.boom.drift': 0.0, 'leak.stick.drift': 0.0})
    np.testing.assert_allclose(model.predict_velocity(moving)[5:, 1] - no_leak.predict_velocity(moving)[5:, 1],
                               -0.004)
    save_model(model, tmp_path / 'again.yaml')
    assert load_model(tmp_path / 'again.yaml') == model
