"""tools/episode_trace.py: one start of a shipped policy on two plants, step by step (real simulator, real
policy); the per-step record agrees with the episode's outcome and its done_step."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from exact.operators.criteria import REACH_TOLERANCE

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location('episode_trace', ROOT / 'tools/episode_trace.py')
episode_trace = importlib.util.module_from_spec(spec)
spec.loader.exec_module(episode_trace)


def test_two_plants_traced_step_by_step(tmp_path, capsys):
    out = tmp_path / 'trace'
    rc = episode_trace.main(['--policy', str(ROOT / 'params/policies/reach_cpu'), '--seed', '1000003',
                             '--plant', 'home=realistic', '--plant', 'worn', '--max-steps', '25',
                             '--threads', '1', '--no-progress', '-o', str(out)])
    assert rc == 0 and 'task done at step' in capsys.readouterr().out
    data = json.loads((out / 'trace.json').read_text())
    assert data['task'] == 'reach' and list(data['traces']) == ['home', 'worn']
    for t in data['traces'].values():
        n = t['steps']
        assert 1 <= n <= 25 and len(t['criterion']) == len(t['qdot']) == len(t['valves']) == n
        inside = np.array(t['criterion']) <= REACH_TOLERANCE
        assert t['success'] == bool(inside[-1]) and t['tip_error_m'] == pytest.approx(t['criterion'][-1])
        if t['done_step'] is None:
            assert not inside[-1]
        else:  # inside from done_step on, outside the step before
            assert inside[t['done_step'] - 1:].all() and (t['done_step'] == 1 or not inside[t['done_step'] - 2])
    home, worn = data['traces']['home'], data['traces']['worn']
    assert home['start_joints'] == worn['start_joints'] and home['valves'] != worn['valves']  # one start, two plants
    assert (out / 'trace.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_a_plant_named_twice_is_an_error():
    with pytest.raises(SystemExit, match="distinct NAME=PLANT, got 'a=worn'"):
        episode_trace.parse_plants(['a=cold', 'a=worn'])
    assert episode_trace.parse_plants(['cold', 'x=/p/fitted.yaml']) == {'cold': 'cold', 'x': '/p/fitted.yaml'}
