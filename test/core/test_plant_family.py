"""Robust training's plant family (exact.hydraulics.family) and exact generate --plant-family (issue 13)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from exact.config import ConfigError
from exact.control.servo import ValveMap
from exact.hydraulics import load_model, load_plant
from exact.hydraulics.family import PlantFamily
from exact.sim.generate import generate


@pytest.fixture(scope='module')
def family():
    return PlantFamily.load('realistic')


def test_a_draw_lies_in_the_ranges_and_repeats_with_its_seed(family):
    a, b = family.sample(np.random.default_rng(5)), family.sample(np.random.default_rng(5))
    assert a == b
    assert a != family.sample(np.random.default_rng(6))
    for _ in range(50):
        d = family.sample(np.random.default_rng(_))
        assert -0.1 <= d['delay'] <= 0.15 and 0.5 <= d['lag'] <= 1.75 and 330 <= d['pump'] <= 520
        assert len(d['dead_zone']) == 4 and all(-0.05 <= w <= 0.07 for w in d['dead_zone'])
        assert d['flow_limit'] == d['speed']  # 'like': top speed and flow limit scale together


def test_the_drawn_plant_is_the_base_with_the_draw_applied(family, tmp_path):
    real = load_plant('realistic')
    drawn = {'delay': 0.1, 'lag': 2.0, 'dead_zone': [0.05, -0.04, 0.0, 0.02], 'speed': 0.8, 'flow_limit': 0.8,
             'pump': 350.0}
    m = load_model(family.write(drawn, tmp_path / 'p.yaml'))
    names = ['delay.swing.delay_s', 'delay.boom.delay_s', 'lag.stick.tau_s', 'flow_sharing.pump_lpm',
             'saturation.bucket.max_speed', 'base.swing.b']
    got = [m.get_params([n])[0] for n in names]  # get_params keeps the model's own order: one at a time
    base = [real.get_params([n])[0] for n in names]
    assert got == pytest.approx([base[0] + 0.1, base[1] + 0.1, 2 * base[2], 350.0, 0.8 * base[4], 0.8 * base[5]])
    # as the machine behaves: the dead zones moved by the draw, per joint (probed like the operators do)
    shift = ValveMap.probe(m).dead_zone() - ValveMap.probe(real).dead_zone()
    assert shift == pytest.approx([0.05, -0.04, 0.0, 0.02], abs=0.021)
    assert PlantFamily.load('realistic').base == family.base  # the family itself is unchanged


@pytest.mark.parametrize('draw, message', [
    ({'effect': 'delay', 'param': 'delay_s', 'op': 'add'}, 'range'),
    ({'effect': 'delay', 'param': 'delay_s', 'op': 'tweak', 'range': [0, 1]}, "'tweak' is not one of"),
    ({'effect': 'backlash', 'param': 'width', 'op': 'add', 'range': [0, 1]}, "no 'backlash' effect"),
    ({'effect': 'delay', 'param': 'tau_s', 'op': 'add', 'range': [0, 1]}, "delay has no 'tau_s'"),
    ({'effect': 'delay', 'param': 'delay_s', 'op': 'add', 'range': [1, 0]}, 'low <= high'),
    ({'effect': 'delay', 'param': 'delay_s', 'op': 'add', 'like': 'speed'}, "no earlier draw named 'speed'"),
    ({'effect': 'flow_sharing', 'param': 'pump_lpm', 'op': 'set', 'range': [300, 400], 'per': 'joint'},
     'is per joint but'),
    ({'effect': 'delay', 'param': 'delay_s', 'op': 'add', 'range': [0, 1], 'sigma': 2}, "unknown keys ['sigma']"),
])
def test_a_bad_family_file_names_the_file_and_the_draw(tmp_path, draw, message):
    path = tmp_path / 'fam.yaml'
    path.write_text(json.dumps({'name': 'bad', 'base': 'realistic', 'draws': [draw]}))
    with pytest.raises(ConfigError) as err:
        PlantFamily.load(path)
    assert str(path) in str(err.value) and message in str(err.value), str(err.value)


def test_an_unknown_family_lists_the_known_ones():
    with pytest.raises(FileNotFoundError, match=r"no plant family 'nope'.*\['realistic'\]"):
        PlantFamily.load('nope')


def test_generate_records_each_episode_on_its_own_drawn_plant(tmp_path, family):
    r = generate('reach', 2, tmp_path / 'a', seed=3, render=False, progress=False, plant_family='realistic')
    again = generate('reach', 2, tmp_path / 'b', seed=3, render=False, progress=False, plant_family='realistic')
    assert [x.plant_draw for x in r] == [x.plant_draw for x in again]
    assert r[0].plant_draw != r[1].plant_draw
    for x in r:
        written = load_model(x.plant)
        assert Path(x.plant).parent == tmp_path / 'a' / 'plants'
        assert written.get_params(['flow_sharing.pump_lpm'])[0] == pytest.approx(x.plant_draw['pump'])
    # the drawn machine changes what the operator's episode looks like (same start state and operator seed)
    home = generate('reach', 2, tmp_path / 'c', seed=3, render=False, progress=False)
    assert [x.steps for x in home] != [x.steps for x in r]


def test_generate_cli_writes_the_draws_and_refuses_plant_with_family(tmp_path):
    out = tmp_path / 'g'
    cmd = [sys.executable, '-m', 'exact', 'generate', '--task', 'reach', '--episodes', '1', '--out', str(out),
           '--no-render', '--workers', '1', '--plant-family', 'realistic']
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    meta = json.loads((out / 'generate.json').read_text())
    assert meta['plant_family'] == 'realistic'
    ep = meta['episodes'][0]
    assert ep['plant'] == 'plants/episode_000.yaml' and set(ep['plant_draw']) >= {'delay', 'dead_zone', 'pump'}
    bad = subprocess.run(cmd[:-2] + ['--plant', 'worn', '--plant-family', 'realistic', '--overwrite'],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and 'not both' in bad.stderr
