"""The stand-in machines of params/plants/ (issue 13): each loads, differs from the realistic plant the way its
README row says (probed with the valve map the operators and the pretest use) and was used by no demonstration."""

import json
from pathlib import Path

import numpy as np
import pytest

from exact.constants import NEUTRAL
from exact.control.servo import ValveMap
from exact.hydraulics import load_plant, plants_dir

STAND_INS = ('worn', 'new', 'cold', 'heavy_bucket', 'leaky_boom')
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def maps():
    return {name: ValveMap.probe(load_plant(name)) for name in ('realistic', *STAND_INS)}


def _top(vm):
    pos, neg = vm.full_speed()
    return np.abs(pos), np.abs(neg)


def test_every_stand_in_is_documented_and_named_by_its_file():
    readme = (plants_dir() / 'README.md').read_text()
    for name in STAND_INS:
        assert f'| `{name}` |' in readme
        assert load_plant(name).name == name


def test_worn_is_later_wider_and_slower(maps):
    worn, real = load_plant('worn'), load_plant('realistic')
    assert worn.get_params(['delay.boom.delay_s'])[0] == pytest.approx(real.get_params(['delay.boom.delay_s'])[0] + 0.1)
    assert np.allclose(maps['worn'].dead_zone() - maps['realistic'].dead_zone(), 0.05, atol=0.021)
    for w, r in zip(_top(maps['worn']), _top(maps['realistic'])):
        assert np.allclose(w / r, 0.85, atol=0.02)
    assert worn.get_params(['flow_sharing.pump_lpm'])[0] == pytest.approx(0.8 * 430.0)


def test_new_is_quicker_narrower_and_stronger(maps):
    new = load_plant('new')
    assert new.get_params(['delay.boom.delay_s'])[0] < 0.2
    assert np.all(maps['new'].dead_zone() < maps['realistic'].dead_zone())
    for n, r in zip(_top(maps['new']), _top(maps['realistic'])):
        assert np.all(n > r * 1.05)


def test_cold_is_slower_by_the_viscosity_law_and_reads_no_oil_signal(maps):
    cold = load_plant('cold')
    assert 'oil_temperature' not in [e.name for e in cold.effects]
    ratio = _top(maps['cold'])[0] / _top(maps['realistic'])[0]
    assert np.allclose(ratio, [0.71, 0.71, 0.76, 0.76], atol=0.015)
    assert np.allclose(maps['cold'].dead_zone(), maps['realistic'].dead_zone())


def test_heavy_bucket_lifts_slower_and_lowers_faster(maps):
    (up_h, down_h), (up_r, down_r) = _top(maps['heavy_bucket']), _top(maps['realistic'])
    assert up_h[1] == pytest.approx(0.8 * up_r[1], rel=0.02)      # boom up (commands above neutral)
    assert down_h[1] == pytest.approx(1.116 * down_r[1], rel=0.02)  # pump-limited
    assert up_h[0] < up_r[0]                                      # swing


def test_leaky_boom_sinks_at_neutral_through_its_plugin():
    leaky, real = load_plant('leaky_boom'), load_plant('realistic')
    assert 'leaky_cylinder' in [e.name for e in leaky.effects]
    valves = np.full((50, 4), float(NEUTRAL))
    q0 = np.array([0.0, 0.3, -1.5, -1.0])
    q_leak, _ = leaky.simulate(valves, q0)
    q_real, _ = real.simulate(valves, q0)
    assert np.allclose(q_real[-1], q0)
    assert q_leak[-1, 1] - q0[1] == pytest.approx(-0.004 * 50 * 0.1, rel=0.05)
    assert q_leak[-1, 2] < q0[2] and q_leak[-1, 0] == q0[0]


def test_no_demonstration_used_a_stand_in():
    records = [*ROOT.glob('bags/*generate.json'), *ROOT.glob('bags/*/generate.json')]
    assert records
    for path in records:
        plant = json.loads(path.read_text()).get('plant', 'realistic')
        assert Path(str(plant)).stem not in STAND_INS, path
