"""The shipped policies (params/policies/*: reach_cpu, dig_dump_cpu, dig_dump_return_cpu): each loads on both
backends, is the cpu.yaml recipe, and the current code computes on a recorded input what it computed when the policy
was exported (reference.json)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from exact.policy.config import INPUT_FIELDS, load_policy_config
from exact.policy.export import CHECK_TOLERANCE, REFERENCE, read_manifest, reference_outputs
from exact.policy.training.dataset import resolve_task_config

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p for p in (ROOT / 'params' / 'policies').iterdir() if p.is_dir())
#: Fields that may differ from params/policy/cpu.yaml: the seed of each member, how many trainings one run holds,
#: and inference settings that are not part of the weights (the execution a dig task's export is given).
FREE = ('seed', 'members', 'inference_autocast', 'device', 'temporal_ensemble_mode', 'temporal_ensemble_m')
#: What each shipped policy is: its action space, and the execution its task's recipe runs (the README's table).
SHIPPED_AS = {'reach_cpu': ('valve', 'ensemble', -0.2), 'dig_dump_cpu': ('valve', 'ensemble', 0.01),
              'dig_dump_return_cpu': ('joint', 'ensemble', 0.01)}
TASK = {'reach_cpu': 'reach', 'dig_dump_cpu': 'dig_dump', 'dig_dump_return_cpu': 'dig_dump_return'}


def test_the_policies_shipped_are_the_ones_the_readme_names():
    assert sorted(p.name for p in SHIPPED) == sorted(SHIPPED_AS) == sorted(TASK)


@pytest.mark.parametrize('shipped', SHIPPED, ids=lambda p: p.name)
def test_the_shipped_policy_is_the_cpu_recipe_with_three_members(shipped):
    manifest = read_manifest(shipped)
    recipe, _ = resolve_task_config(load_policy_config(ROOT / 'params' / 'policy' / 'cpu.yaml'), TASK[shipped.name])
    recipe = recipe.to_dict()
    assert len(manifest['members']) == recipe['members'] == 3
    assert [m['config']['seed'] for m in manifest['members']] == [0, 1, 2]
    for m in manifest['members']:
        diff = {k: (v, recipe[k]) for k, v in m['config'].items() if k not in FREE and v != recipe[k]}
        assert not diff, f'shipped member differs from cpu.yaml: {diff}'
        assert m['step'] == recipe['training_steps']
    assert manifest['check']['ok'] and manifest['check']['recorded_steps'] > 0
    assert set(INPUT_FIELDS) <= set(manifest['members'][0]['config'])
    execution = manifest['execution']
    assert (manifest['outputs']['actions']['action_mode'], execution['temporal_ensemble_mode'],
            execution['temporal_ensemble_m']) == SHIPPED_AS[shipped.name]
    size = sum(f.stat().st_size for f in shipped.iterdir())
    assert size < 64e6  # what the repository carries [bytes]


@pytest.mark.parametrize('backend', ['torch', 'onnxruntime'])
@pytest.mark.parametrize('shipped', SHIPPED, ids=lambda p: p.name)
def test_the_current_code_reproduces_the_recorded_outputs(shipped, backend):
    ref = json.loads((shipped / REFERENCE).read_text())
    now = reference_outputs(shipped, ROOT / ref['bag'], ref['steps'], backend)
    want, got = np.asarray(ref['chunks']), np.asarray(now['chunks'])
    assert got.shape == want.shape == (3, len(ref['steps']), 30, 4)
    assert np.max(np.abs(got - want)) <= CHECK_TOLERANCE
    assert np.std(want) > 0.1  # a trained policy's chunks, not constants
