"""The shipped reach policy (params/policies/reach_cpu): it loads on both backends, it is the cpu.yaml recipe, and
the current code computes on a recorded input what it computed when the policy was exported (reference.json)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from exact.policy.config import INPUT_FIELDS, load_policy_config
from exact.policy.export import CHECK_TOLERANCE, REFERENCE, read_manifest, reference_outputs

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / 'params' / 'policies' / 'reach_cpu'
#: Fields that may differ from params/policy/cpu.yaml: the seed of each member, how many trainings one run holds,
#: and inference settings that are not part of the weights.
FREE = ('seed', 'members', 'inference_autocast', 'device')


def test_the_shipped_policy_is_the_cpu_recipe_with_three_members():
    manifest = read_manifest(SHIPPED)
    recipe = load_policy_config(ROOT / 'params' / 'policy' / 'cpu.yaml').to_dict()
    assert len(manifest['members']) == recipe['members'] == 3
    assert [m['config']['seed'] for m in manifest['members']] == [0, 1, 2]
    for m in manifest['members']:
        diff = {k: (v, recipe[k]) for k, v in m['config'].items() if k not in FREE and v != recipe[k]}
        assert not diff, f'shipped member differs from cpu.yaml: {diff}'
        assert m['step'] == recipe['training_steps']
    assert manifest['check']['ok'] and manifest['check']['recorded_steps'] > 0
    assert set(INPUT_FIELDS) <= set(manifest['members'][0]['config'])
    size = sum(f.stat().st_size for f in SHIPPED.iterdir())
    assert size < 64e6  # what the repository carries [bytes]


@pytest.mark.parametrize('backend', ['torch', 'onnxruntime'])
def test_the_current_code_reproduces_the_recorded_outputs(backend):
    ref = json.loads((SHIPPED / REFERENCE).read_text())
    now = reference_outputs(SHIPPED, ROOT / ref['bag'], ref['steps'], backend)
    want, got = np.asarray(ref['chunks']), np.asarray(now['chunks'])
    assert got.shape == want.shape == (3, len(ref['steps']), 30, 4)
    assert np.max(np.abs(got - want)) <= CHECK_TOLERANCE
    assert np.std(want) > 0.1  # a trained policy's chunks, not constants
