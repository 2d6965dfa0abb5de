"""Onboard inference: exports (ONNX + policy.json), the onnxruntime backend against torch, the in-graph resize,
the numeric mode chosen for the machine, and the errors of bad exports."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import cv2
import numpy as np
import pytest
import torch

from exact.constants import NEUTRAL
from exact.policy.checkpoint import CheckpointError, load_checkpoint, run_checkpoints, save_checkpoint
from exact.policy.config import PolicyConfig
from exact.policy.export import CHECK_TOLERANCE, check_export, export_policy, load_policy, read_manifest
from exact.policy.inference import PolicyAverage, PolicyRunner
from exact.policy.model.act import build_act
from exact.policy.normalize import Normalizer
from exact.policy.runtime import BF16_MARGIN, PolicyGraph, TorchEngine, native_bf16, resolve_autocast

torch.set_num_threads(1)

DZ = (0.2, 0.15, 0.18, 0.2)
SMALL = dict(image_height=32, image_width=48, chunk_size=5, hidden_dim=32, num_heads=4, ff_dim=64, encoder_layers=1,
             decoder_layers=1, cvae_encoder_layers=1, backbone_base_width=8, norm_groups=4,
             backbone_blocks=(1, 1, 1, 1), dropout=0.0, valve_dead_zone=DZ, inference_autocast='none')


def make_run(root, members: int = 2, **changes):
    """A run of ``members`` random members (each its own weights and statistics) as exact train writes it."""
    cfg = PolicyConfig(**{**SMALL, **changes})
    for i in range(members):
        torch.manual_seed(i)
        rng = np.random.default_rng(i)
        norm = Normalizer.fit([rng.normal(size=(40, 4))], [NEUTRAL + 3000 * rng.normal(size=(40, 4))],
                              cfg.valve_dead_zone)
        save_checkpoint(root / f'member_{i}' / 'checkpoint.pt', build_act(cfg), norm, extra={'task': 'reach'})
    return root


@pytest.fixture(scope='module')
def exported(tmp_path_factory):
    """A 2-member run exported by the command line with a 2x in-graph resize (64x96 frames -> the 32x48 model),
    checked on 3 recorded steps of a reach bag (the one export of this module: ONNX exports take seconds)."""
    root = tmp_path_factory.mktemp('export')
    run = make_run(root / 'run')
    out = root / 'out'
    cmd = [sys.executable, '-m', 'exact', 'export', str(run), '-o', str(out), '--input-size', '64x96',
           '--data', 'bags/reach', '--steps', '3']
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr
    assert 'exported 2 member(s)' in res.stdout and 'input 64x96 (model 32x48)' in res.stdout
    assert '-> OK' in res.stdout
    return run, out, read_manifest(out)


def frames(seed: int, hw=(64, 96)):
    return {'camera': np.random.default_rng(seed).integers(0, 256, (*hw, 3), dtype=np.uint8)}


def test_manifest_holds_what_inference_needs_besides_the_graph(exported):
    run, out, manifest = exported
    assert read_manifest(out) == json.loads((out / 'policy.json').read_text())
    images = manifest['inputs']['images']
    assert (images['input_height'], images['input_width'], images['model_height'], images['model_width']) == (
        64, 96, 32, 48)
    assert images['streams'] == ['camera'] and images['resize'] == 'mean pooling inside the graph'
    assert manifest['inputs']['state']['fields'] == ['swing', 'boom', 'stick', 'bucket']
    assert manifest['valve_decoding']['dead_zone'] == list(DZ) and manifest['valve_decoding']['neutral'] == NEUTRAL
    assert manifest['execution']['chunk_size'] == 5 and manifest['source_revision']
    assert len(manifest['members']) == 2
    for i, m in enumerate(manifest['members']):
        assert (out / m['onnx']).stat().st_size > 10_000 and (out / m['checkpoint']).is_file()
        assert m['normalizer'] == torch.load(run / f'member_{i}' / 'checkpoint.pt', weights_only=True)['normalizer']
    # the export directory stands for its members wherever a run is accepted
    assert run_checkpoints(out) == [out / 'member_0.pt', out / 'member_1.pt']


def test_onnxruntime_matches_torch_on_random_and_recorded_inputs(exported, tmp_path):
    _, out, _ = exported
    result = check_export(out, bags=['bags/reach'], steps=10, write=False)
    assert result['members'] == 2 and result['recorded_steps'] == 10 and result['random_inputs'] == 8
    assert result['ok'] and result['max_abs_diff_normalised'] <= CHECK_TOLERANCE
    # through the runners, step by step with ensembling: the same actions
    ort, ref = load_policy(out, 'onnxruntime'), load_policy(out, 'torch', autocast='none')
    assert isinstance(ort, PolicyAverage) and len(ort.members) == 2 and ort.numerics[0] == 'none'
    for r in (ort, ref):
        r.reset()
    for k in range(6):
        joints = np.array([0.1, 0.4 + 0.05 * k, 1.2, 0.6])
        a, b = ort.step(joints, frames(k)), ref.step(joints, frames(k))
        np.testing.assert_allclose(a.chunk, b.chunk, atol=1.0)  # valve counts: 1e-4 normalised is < 1 count
        np.testing.assert_allclose(ort.normalizer.encode_action(a.action), ref.normalizer.encode_action(b.action),
                                   atol=CHECK_TOLERANCE)


def test_a_checkpoint_runs_on_onnxruntime_exported_in_memory(exported):
    run, _, _ = exported
    path = run / 'member_0' / 'checkpoint.pt'
    ort = PolicyRunner.from_checkpoint(path, backend='onnxruntime', threads=1)
    ref = PolicyRunner.from_checkpoint(path, autocast='none')
    joints = np.array([0.0, 0.5, 1.0, 0.5])
    img = frames(3, (32, 48))
    assert ort.engine.name == 'onnxruntime' and ref.engine.name == 'torch'
    np.testing.assert_allclose(ort.predict_chunk(joints, img, decode=False), ref.predict_chunk(joints, img,
                                                                                               decode=False),
                               atol=1e-4)


def test_in_memory_exports_are_reused_only_for_the_same_weights(exported, monkeypatch):
    """An evaluation builds every member's engine twice (offline, closed loop); the second is the first export's
    bytes, while a graph whose weights differ in one parameter is exported anew."""
    from exact.policy import runtime

    run, _, _ = exported
    calls = []
    real = runtime._export
    monkeypatch.setattr(runtime, '_export', lambda graph, optimize: calls.append(optimize) or real(graph, optimize))
    monkeypatch.setattr(runtime, '_EXPORTS', type(runtime._EXPORTS)())
    path = run / 'member_0' / 'checkpoint.pt'
    first = PolicyRunner.from_checkpoint(path, backend='onnxruntime', threads=1)
    second = PolicyRunner.from_checkpoint(path, backend='onnxruntime', threads=1)  # loaded anew: other objects
    assert len(calls) == 1
    joints, img = np.array([0.0, 0.5, 1.0, 0.5]), frames(5, (32, 48))
    np.testing.assert_array_equal(first.predict_chunk(joints, img, decode=False),
                                  second.predict_chunk(joints, img, decode=False))
    changed = load_checkpoint(path)
    with torch.no_grad():
        next(changed.model.parameters()).view(-1)[0] += 1e-3
    third = PolicyRunner(changed.model, changed.normalizer, backend='onnxruntime', threads=1)
    assert len(calls) == 2
    assert not np.array_equal(third.predict_chunk(joints, img, decode=False),
                              first.predict_chunk(joints, img, decode=False))
    # another input size is another graph; the cache stays bounded
    PolicyRunner(changed.model, changed.normalizer, backend='onnxruntime', threads=1, input_size=(64, 96))
    assert len(calls) == 3 and len(runtime._EXPORTS) == 3 <= runtime.EXPORT_CACHE_SIZE


def test_an_export_carries_the_execution_it_was_given(tmp_path):
    """``exact export --execution ensemble:m=0.01`` (the dig tasks' recipe): both backends run the export so without
    being told, the weights are the training's; a run-time-only execution is refused, naming the spec."""
    run = make_run(tmp_path / 'run', members=1, temporal_ensemble_m=-0.2)
    out = tmp_path / 'out'
    manifest = export_policy(run, out, execution='ensemble:m=0.01')
    assert manifest['execution']['temporal_ensemble_m'] == 0.01 and manifest['execution']['set_at_export'] == \
        'ensemble:m=0.01'
    assert all(m['config']['temporal_ensemble_m'] == 0.01 for m in read_manifest(out)['members'])
    trained = load_checkpoint(run / 'member_0' / 'checkpoint.pt')
    shipped = load_checkpoint(out / 'member_0.pt')
    assert trained.config.temporal_ensemble_m == -0.2 and shipped.config.temporal_ensemble_m == 0.01
    assert all(torch.equal(v, shipped.model.state_dict()[k]) for k, v in trained.model.state_dict().items())
    for backend in ('torch', 'onnxruntime'):
        runner = load_policy(out, backend)
        assert (runner.ensembler.mode, runner.ensembler.m) == ('ensemble', 0.01)
    assert export_policy(run, tmp_path / 'off', execution='off')['execution']['temporal_ensemble_mode'] == 'off'
    assert export_policy(run, tmp_path / 'plain')['execution']['temporal_ensemble_m'] == -0.2
    with pytest.raises(ValueError, match="horizon:h=10.*--execution"):
        export_policy(run, tmp_path / 'h', execution='horizon:h=10')


def test_the_in_graph_resize_is_area_interpolation(exported):
    run, _, _ = exported
    runner = PolicyRunner.from_checkpoint(run / 'member_0' / 'checkpoint.pt', autocast='none')
    pooled = PolicyRunner.from_checkpoint(run / 'member_0' / 'checkpoint.pt', autocast='none', input_size=(64, 96))
    joints = np.array([0.1, 0.3, 1.1, 0.4])
    big = frames(5)
    small = {'camera': cv2.resize(big['camera'], (48, 32), interpolation=cv2.INTER_AREA)}
    a = pooled.predict_chunk(joints, big, decode=False)
    b = runner.predict_chunk(joints, small, decode=False)  # cv2 rounds its mean to uint8: a small difference
    assert np.max(np.abs(a - b)) < 0.05 * np.max(np.abs(b)) + 1e-3
    with pytest.raises(ValueError, match='whole factor'):
        PolicyGraph(runner.model, (50, 96))
    with pytest.raises(ValueError, match=r"images\['camera'\]: expected uint8 \(64, 96, 3\)"):
        pooled.predict_chunk(joints, frames(1, (32, 48)))


def test_auto_numerics_pick_fp32_where_bf16_is_not_native(exported):
    run, _, _ = exported
    runner = PolicyRunner.from_checkpoint(run / 'member_0' / 'checkpoint.pt')
    graph = runner.engine.graph
    native, why = native_bf16(torch.device('cpu'))
    mode, reason = resolve_autocast('auto', graph, torch.device('cpu'))
    assert mode in ('none', 'bfloat16') and reason.startswith('auto: ')
    if not native:  # e.g. the AMD EPYC of CI: bf16 would be emulated, several times slower
        assert mode == 'none' and 'neither amx_bf16 nor avx512_bf16' in reason
    else:  # timed: the reason carries both numbers, and bf16 only where it was clearly faster
        assert 'fp32' in reason and 'bf16' in reason and 'ms' in reason
        fp32_ms, bf16_ms = (float(x) for x in re.findall(r'fp32 ([0-9.]+) ms, bf16 ([0-9.]+) ms', reason)[0])
        slack = 0.1  # both printed to 0.1 ms
        if mode == 'bfloat16':
            assert bf16_ms <= BF16_MARGIN * fp32_ms + slack, reason
        else:
            assert bf16_ms >= BF16_MARGIN * fp32_ms - slack, reason
    assert resolve_autocast('bfloat16', graph, torch.device('cpu')) == ('bfloat16', 'as configured')
    with pytest.raises(ValueError, match="inference_autocast: 'fp16'"):
        resolve_autocast('fp16', graph, torch.device('cpu'))
    # the engine of a checkpoint whose config says auto: resolved once, the reason kept for the log
    assert TorchEngine(graph, 'cpu', 'auto').reason == reason or native


def test_bad_exports_are_refused_naming_the_file(exported, tmp_path):
    _, out, _ = exported
    with pytest.raises(ValueError, match="backend: 'tensorrt'"):
        load_policy(out, 'tensorrt')
    broken = tmp_path / 'broken'
    broken.mkdir()
    (broken / 'policy.json').write_text('{"format": "something-else"}')
    with pytest.raises(CheckpointError, match=r'broken/policy.json: not an ExACT policy export'):
        load_policy(broken, 'onnxruntime')
    missing = tmp_path / 'missing'
    missing.mkdir()
    manifest = read_manifest(out)
    (missing / 'policy.json').write_text(json.dumps(manifest))
    with pytest.raises(CheckpointError, match=r'members\[0\]\.onnx: .*member_0.onnx not found'):
        load_policy(missing, 'onnxruntime')
    corrupt = tmp_path / 'corrupt'
    corrupt.mkdir()
    for m in manifest['members']:
        (corrupt / m['checkpoint']).write_bytes((out / m['checkpoint']).read_bytes())
        (corrupt / m['onnx']).write_bytes(b'not an onnx file')
    (corrupt / 'policy.json').write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r'corrupt/member_0.onnx: onnxruntime cannot load it'):
        load_policy(corrupt, 'onnxruntime')
    with pytest.raises(CheckpointError, match='caller expects'):
        load_policy(out, 'onnxruntime', expected={'image_streams': ['camera', 'dig', 'dump']})


def test_the_check_fails_on_a_graph_that_no_longer_matches(exported, tmp_path):
    run, out, manifest = exported
    assert manifest['check']['recorded_steps'] == 3 and manifest['check']['ok']  # stored by the command line
    changed = tmp_path / 'changed'
    changed.mkdir()
    for m in manifest['members']:
        (changed / m['onnx']).write_bytes((out / m['onnx']).read_bytes())
    (changed / 'policy.json').write_text(json.dumps(manifest))
    torch.manual_seed(99)  # other weights behind the same ONNX files
    for m in manifest['members']:
        save_checkpoint(changed / m['checkpoint'], build_act(PolicyConfig(**SMALL)),
                        Normalizer.from_dict(m['normalizer']))
    result = check_export(changed, random_inputs=2)
    assert not result['ok'] and result['max_abs_diff_normalised'] > 1e-2
    assert read_manifest(changed)['check']['ok'] is False
    res = subprocess.run([sys.executable, '-m', 'exact', 'export', str(run)], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 2 and 'give -o DIR' in res.stderr


def test_the_check_tolerance_grows_with_the_value_as_allclose():
    from exact.policy.export import CHECK_RTOL, tolerance_ratio

    big = np.array([[2.45, -0.3]])
    # the 24-demonstration dig_dump member's worst difference (1.35e-4 at 2.45): within the allclose bound
    ratio = tolerance_ratio(big, big + [[1.35e-4, 0.0]])
    assert ratio == pytest.approx(1.35e-4 / (CHECK_TOLERANCE + CHECK_RTOL * 2.45)) and ratio < 1.0
    # at a small value the absolute bound (2e-4) binds; a little over the bound fails at any value
    assert tolerance_ratio(np.array([0.1]), np.array([0.1 + 1.35e-4])) < 1.0
    assert tolerance_ratio(np.array([0.1]), np.array([0.1 + 2.2e-4])) > 1.0
    assert tolerance_ratio(big, big * (1 + 1.01 * (CHECK_TOLERANCE / 2.45 + CHECK_RTOL))) > 1.0
    assert tolerance_ratio(big, big) == 0.0
