"""Exported policies: every member as ONNX (and a weights-only checkpoint), plus ``policy.json`` with all that
inference needs outside the graph; and one loader for exports, checkpoints and runs.

    export_policy('runs/reach', 'params/policies/reach_cpu')         # RUN/member_* -> DIR/member_*.onnx + .pt
    export_policy('runs/reach', 'out/', input_size=(480, 640))       # the resize to 96x128 inside the graph
    check_export('params/policies/reach_cpu', bags=['bags/reach/episode_007'])   # torch vs onnxruntime
    runner = load_policy('params/policies/reach_cpu', backend='onnxruntime')     # a PolicyRunner / PolicyAverage

An export directory::

    policy.json        format 'exact-policy-export-1'; inputs (state fields and normalisation, image streams,
                       sizes and pixel normalisation), outputs (action space, valve decoding: dead zones,
                       neutral, range), execution (temporal ensembling), members (files, normalisers, configs,
                       training step, source revision), the exporting revision and the last check
    member_<i>.onnx    the graph of ``exact.policy.runtime.PolicyGraph`` (normalised in, normalised chunk out)
    member_<i>.pt      the member's weights-only checkpoint (no optimizer state): torch, the reference backend

The graph's inputs are normalised (``(x - state_mean) / state_std``; ``(rgb / 255 - IMAGE_MEAN) / IMAGE_STD``),
its output is the standardised action space; ``policy.json`` gives the numbers to go from and to data units, so a
runtime without ExACT can use the files.
"""

from __future__ import annotations

import datetime
import json
import os
import shutil
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from exact.constants import JOINT_NAMES, NEUTRAL, VALVE_MAX, VALVE_MIN
from exact.policy.checkpoint import CheckpointError, load_checkpoint, run_checkpoints, save_checkpoint, source_revision
from exact.policy.config import PolicyConfig
from exact.policy.inference import PolicyAverage, PolicyRunner
from exact.policy.normalize import IMAGE_MEAN, IMAGE_STD, MIN_EFFECTIVE, Normalizer
from exact.policy.runtime import BACKENDS, OPSET, OnnxEngine, PolicyGraph, onnx_bytes

FORMAT = 'exact-policy-export-1'
MANIFEST = 'policy.json'
#: The torch-onnxruntime difference an export's ``check_export`` accepts, element by element, as numpy's
#: ``allclose``: ``|torch - onnx| <= CHECK_TOLERANCE + CHECK_RTOL * |torch|`` [normalised action units]. fp32
#: rounding grows with the value: a dig_dump member (outputs up to 4) differed by 1.35e-4 at 2.45 on 4 recorded
#: steps of 480 (0.12 valve counts; docs/onboard-inference.md), 0.84 of this bound. The absolute part is 2e-4
#: (1e-4 until 2026-12-24): the 48-demonstration dig_dump member 0 is offset by a near-uniform 0.9-1.03e-4 on 4 of
#: 2880 recorded chunks at outputs near 0 (1.01 of the old bound), fp32 rounding in an intermediate, not in the
#: output; 2e-4 normalised is under 0.2 valve counts, below the integer count the bridge sends, while a broken
#: export differs by more than 1e-2 (test_policy_export).
CHECK_TOLERANCE = 2e-4
CHECK_RTOL = 1e-4


def is_export(path: str | Path) -> bool:
    """Whether ``path`` is an export directory (holds ``policy.json``)."""
    return (Path(path) / MANIFEST).is_file()


def export_policy(source: str | Path | Sequence[str | Path], out_dir: str | Path,
                  input_size: tuple[int, int] | None = None, on_member: Callable[[int, int], None] | None = None,
                  execution: str | None = None) -> dict[str, Any]:
    """Export the checkpoints ``source`` stands for (a file, a run, a run of members, or a list) into ``out_dir``.

    ``input_size``: (H, W) of the images the exported graph takes (a whole multiple of the model's size, resized
    inside the graph); default the model's. ``on_member(i, n)`` is called before member i of n. ``execution``:
    the execution the export runs with by default ('ensemble[:m=M]' or 'off'; e.g. the dig tasks' recipe
    'ensemble:m=0.01'), stored as the members' ``temporal_ensemble_mode`` / ``_m`` (inference settings, not
    weights), so the node, ``exact eval`` and ``exact pretest`` run it so unless told otherwise; default the
    training config's. Returns the manifest (also written to ``out_dir/policy.json``).
    """
    set_execution = _stored_execution(execution)
    paths = _checkpoint_paths(source)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    members = []
    first: PolicyConfig | None = None
    for i, path in enumerate(paths):
        if on_member is not None:
            on_member(i, len(paths))
        ckpt = load_checkpoint(path, device='cpu')
        set_execution(ckpt)
        if first is not None:
            _check_member(first, ckpt.config, path)
        first = first or ckpt.config
        graph = PolicyGraph(ckpt.model, input_size)
        (out / f'member_{i}.onnx').write_bytes(onnx_bytes(graph))
        save_checkpoint(out / f'member_{i}.pt', ckpt.model, ckpt.normalizer, step=ckpt.step,
                        extra={**ckpt.extra, 'exported_from': str(path)}, revision=ckpt.revision)
        members.append({'onnx': f'member_{i}.onnx', 'checkpoint': f'member_{i}.pt', 'source': str(path),
                        'step': ckpt.step, 'revision': ckpt.revision, 'normalizer': ckpt.normalizer.to_dict(),
                        'config': ckpt.config.to_dict()})
    manifest = _manifest(first, graph.input_hw, members)
    manifest['execution']['set_at_export'] = execution
    _write_json(out / MANIFEST, manifest)
    return manifest


def _stored_execution(spec: str | None) -> Callable[[Any], None]:
    """What ``export_policy(execution=spec)`` does to each loaded checkpoint: sets its config's execution fields
    (the model keeps its config object, which ``save_checkpoint`` writes). Only what those two fields can hold."""
    if spec is None:
        return lambda ckpt: None
    from dataclasses import replace

    from exact.policy.execution import parse_execution

    ex = parse_execution(spec)
    if ex.kind not in ('ensemble', 'off'):
        raise ValueError(f"execution {spec!r}: an export stores 'ensemble[:m=M]' or 'off' (the members' "
                         f"temporal_ensemble_mode and _m); give {ex.kind!r} at run time (--execution)")

    def apply(ckpt) -> None:
        cfg = ckpt.config
        ckpt.config = ckpt.model.config = replace(cfg, temporal_ensemble_mode=ex.kind,
                                                  temporal_ensemble_m=cfg.temporal_ensemble_m if ex.m is None
                                                  else ex.m)
    return apply


def _manifest(cfg: PolicyConfig, input_hw: tuple[int, int], members: list[dict]) -> dict[str, Any]:
    dz = members[0]['normalizer'].get('action_dead_zone')
    return {
        'format': FORMAT,
        'task_streams': list(cfg.image_streams),
        'inputs': {
            'state': {'name': 'state', 'shape': [1, cfg.state_input_dim],
                      'fields': list(JOINT_NAMES) + (['tip_x', 'tip_y', 'tip_z'] if cfg.tip_input else []),
                      'units': 'rad (tip: m, exact.policy.features)',
                      'normalisation': '(x - state_mean) / state_std, per member'},
            'images': {'name': 'images', 'shape': [1, cfg.num_streams, 3, *input_hw],
                       'streams': list(cfg.image_streams),
                       'input_height': input_hw[0], 'input_width': input_hw[1],
                       'model_height': cfg.image_height, 'model_width': cfg.image_width,
                       'resize': 'mean pooling inside the graph' if tuple(input_hw) != (cfg.image_height,
                                                                                          cfg.image_width) else None,
                       'layout': 'RGB, channels first', 'normalisation': '(rgb / 255 - image_mean) / image_std',
                       'image_mean': list(IMAGE_MEAN), 'image_std': list(IMAGE_STD)}},
        'outputs': {'actions': {'name': 'actions', 'shape': [1, cfg.chunk_size, cfg.action_dim],
                                'space': 'standardised: a * action_std + action_mean per member, averaged over '
                                         'members, then decoded',
                                'action_mode': cfg.action_mode,
                                'units': 'valve counts' if cfg.action_mode == 'valve' else 'rad'}},
        'valve_decoding': None if dz is None else {
            'dead_zone': dz, 'neutral': NEUTRAL, 'min': VALVE_MIN, 'max': VALVE_MAX,
            'min_effective': MIN_EFFECTIVE,
            'rule': 'u = clip(a, -1, 1); |u| < min_effective -> neutral; else clip(neutral + neutral * sign(u) * '
                    '(dz + |u| (1 - dz)), min, max)'},
        'execution': {'temporal_ensemble_mode': cfg.temporal_ensemble_mode,
                      'temporal_ensemble_m': cfg.temporal_ensemble_m, 'chunk_size': cfg.chunk_size,
                      'rate_hz': 10.0},
        'members': members,
        'onnx_opset': OPSET,
        'torch': torch.__version__,
        'source_revision': source_revision(),
        'exported_at': datetime.datetime.now(datetime.UTC).isoformat(timespec='seconds'),
    }


def read_manifest(path: str | Path) -> dict[str, Any]:
    """The ``policy.json`` of an export directory, checked; ``CheckpointError`` names the file and the field."""
    file = Path(path) / MANIFEST
    try:
        data = json.loads(file.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise CheckpointError(f'{file}: cannot read the export manifest: {exc}') from exc
    if not isinstance(data, dict) or data.get('format') != FORMAT:
        found = data.get('format') if isinstance(data, dict) else type(data).__name__
        raise CheckpointError(f'{file}: not an ExACT policy export (format {found!r}, expected {FORMAT!r})')
    members = data.get('members')
    if not isinstance(members, list) or not members:
        raise CheckpointError(f'{file}: members: expected a non-empty list')
    for i, m in enumerate(members):
        for key in ('onnx', 'checkpoint', 'normalizer', 'config'):
            if key not in m:
                raise CheckpointError(f'{file}: members[{i}] lacks {key!r}')
        for key in ('onnx', 'checkpoint'):
            if not (Path(path) / m[key]).is_file():
                raise CheckpointError(f'{file}: members[{i}].{key}: {Path(path) / m[key]} not found')
    return data


def load_policy(source: str | Path | Sequence[str | Path], backend: str = 'torch', *, device: str | None = None,
                resize: bool = False, autocast: str | None = None, threads: int | None = None,
                expected: PolicyConfig | Mapping[str, Any] | None = None,
                machine_model: str | Path | None = None) -> PolicyRunner:
    """The policy ``source`` stands for, on ``backend``: an export directory, a checkpoint file, a run (or a run of
    members), or several of those (comma-separated text or a list); several members run as one PolicyAverage.

    An export on 'torch' loads its member checkpoints with the export's input size (the same graph the ONNX file
    holds); a checkpoint or run on 'onnxruntime' is exported in memory first (seconds per member).
    ``machine_model``: a fitted valve model (YAML) of the machine: valve commands are decoded for it
    (``exact.policy.decoding``); None or '': the training plant's decoding.
    """
    if backend not in BACKENDS:
        raise ValueError(f'backend: {backend!r} is not one of {list(BACKENDS)}')
    runners = []
    for item in _split(source):
        if is_export(item):
            runners += _export_runners(Path(item), backend, device, resize, autocast, threads, expected)
        else:
            runners += [PolicyRunner.from_checkpoint(p, expected=expected, device=device, resize=resize,
                                                     backend=backend, autocast=autocast, threads=threads)
                        for p in run_checkpoints(item)]
    runner = runners[0] if len(runners) == 1 else PolicyAverage(runners)
    if machine_model:
        from exact.policy.decoding import adapt_runner, machine_decoding

        adapt_runner(runner, machine_decoding(machine_model, dead_zone=runner.config.valve_dead_zone))
    return runner


def _export_runners(path: Path, backend: str, device, resize, autocast, threads, expected) -> list[PolicyRunner]:
    manifest = read_manifest(path)
    hw = (manifest['inputs']['images']['input_height'], manifest['inputs']['images']['input_width'])
    out = []
    for i, m in enumerate(manifest['members']):
        where = f'{path / MANIFEST}:members[{i}]'
        if backend == 'torch':
            out.append(PolicyRunner.from_checkpoint(path / m['checkpoint'], expected=expected, device=device,
                                                    resize=resize, autocast=autocast, input_size=hw))
            continue
        from exact.config import ConfigError
        from exact.policy.checkpoint import check_compatible

        try:
            config = PolicyConfig.from_dict(m['config'], where=f'{where}.config')
            normalizer = Normalizer.from_dict(m['normalizer'], where=f'{where}.normalizer')
        except (ConfigError, ValueError) as exc:
            raise CheckpointError(str(exc)) from exc
        check_compatible(config, expected, path / m['onnx'])
        engine = OnnxEngine(path / m['onnx'], threads, where=str(path / m['onnx']))
        out.append(PolicyRunner(None, normalizer, resize=resize, engine=engine, config=config))
    return out


def check_export(path: str | Path, bags: Iterable[str | Path] = (), random_inputs: int = 8, steps: int = 20,
                 threads: int | None = None, write: bool = True) -> dict[str, Any]:
    """Run every member of the export on torch (its checkpoint) and onnxruntime (its ONNX file) on the same
    inputs -- ``random_inputs`` random normalised ones and up to ``steps`` recorded steps of each bag -- and
    report the largest difference of the normalised chunks (and of the decoded valve counts / joint targets).
    With ``write`` the result is stored in ``policy.json`` under 'check'."""
    path = Path(path)
    manifest = read_manifest(path)
    torch_runner = load_policy(path, 'torch', resize=True, autocast='none')
    ort_runner = load_policy(path, 'onnxruntime', resize=True, threads=threads)
    t_members = getattr(torch_runner, 'members', [torch_runner])
    o_members = getattr(ort_runner, 'members', [ort_runner])
    inputs = list(_random_inputs(t_members[0], random_inputs)) + list(_recorded_inputs(t_members[0], bags, steps))
    worst, worst_decoded, worst_ratio, recorded = 0.0, 0.0, 0.0, 0
    for kind, state, pixels, joints, images in inputs:
        recorded += kind == 'recorded'
        for t, o in zip(t_members, o_members, strict=True):
            if kind == 'recorded':
                state, pixels = t.graph_inputs(joints, images)
            a, b = t.engine(state, pixels), o.engine(state, pixels)
            worst = max(worst, float(np.max(np.abs(a - b))))
            worst_ratio = max(worst_ratio, tolerance_ratio(a, b))
            da = t.normalizer.decode_action(t.normalizer.unstandardize_action(a))
            db = o.normalizer.decode_action(o.normalizer.unstandardize_action(b))
            worst_decoded = max(worst_decoded, float(np.max(np.abs(da - db))))
    result = {'members': len(t_members), 'random_inputs': random_inputs, 'recorded_steps': recorded,
              'bags': [str(b) for b in bags], 'max_abs_diff_normalised': worst,
              'max_abs_diff_decoded': worst_decoded, 'tolerance': CHECK_TOLERANCE, 'rtol': CHECK_RTOL,
              'max_ratio_to_tolerance': worst_ratio, 'ok': worst_ratio <= 1.0,
              'checked_at': datetime.datetime.now(datetime.UTC).isoformat(timespec='seconds')}
    if write:
        manifest['check'] = result
        _write_json(path / MANIFEST, manifest)
    return result


def tolerance_ratio(reference: np.ndarray, other: np.ndarray) -> float:
    """The largest ``|reference - other| / (CHECK_TOLERANCE + CHECK_RTOL * |reference|)``: at most 1 passes."""
    reference = np.asarray(reference, dtype=np.float64)
    diff = np.abs(reference - np.asarray(other, dtype=np.float64))
    return float(np.max(diff / (CHECK_TOLERANCE + CHECK_RTOL * np.abs(reference))))


def _random_inputs(runner: PolicyRunner, n: int):
    cfg = runner.config
    g = torch.Generator().manual_seed(1234)
    for _ in range(n):
        yield ('random', torch.randn(1, cfg.state_input_dim, generator=g).numpy(),
               torch.randn(1, cfg.num_streams, 3, *runner.input_hw, generator=g), None, None)


def _recorded_inputs(runner: PolicyRunner, bags: Iterable[str | Path], steps: int):
    from exact.data import bagio, schema

    streams = runner.config.image_streams
    topics = [schema.JOINT_STATES, *(schema.IMAGE_TOPICS[s] for s in streams)]
    for bag in bagio.bag_paths(list(bags)) if bags else []:
        ep = bagio.load_episode(bag, topics=topics, require=topics)
        for i in np.linspace(0, len(ep) - 1, min(steps, len(ep))).astype(int):
            yield 'recorded', None, None, ep.joints[i], {s: ep.images[s][i] for s in streams}


def _checkpoint_paths(source) -> list[Path]:
    paths = [p for item in _split(source) for p in run_checkpoints(item)]
    if not paths:
        raise CheckpointError(f'{source}: no checkpoints')
    return paths


def _split(source) -> list[str]:
    items = [source] if isinstance(source, (str, Path)) else list(source)
    return [s.strip() for item in items for s in str(item).split(',') if s.strip()]


def _check_member(first: PolicyConfig, config: PolicyConfig, path: Path) -> None:
    from exact.policy.inference import AVERAGE_SHARED

    diffs = [f'{f}: {getattr(first, f)!r} vs {getattr(config, f)!r}' for f in AVERAGE_SHARED
             if getattr(first, f) != getattr(config, f)]
    if diffs:
        raise CheckpointError(f'{path}: differs from the first member: ' + '; '.join(diffs))


def _write_json(path: Path, data: Mapping[str, Any]) -> None:
    tmp = path.with_name(f'.{path.name}.tmp{os.getpid()}')
    tmp.write_text(json.dumps(data, indent=2) + '\n')
    os.replace(tmp, path)


def copy_export(src: str | Path, dst: str | Path) -> None:
    """Copy an export directory (the manifest and the files it names)."""
    manifest = read_manifest(src)
    Path(dst).mkdir(parents=True, exist_ok=True)
    for m in manifest['members']:
        for key in ('onnx', 'checkpoint'):
            shutil.copy2(Path(src) / m[key], Path(dst) / m[key])
    shutil.copy2(Path(src) / MANIFEST, Path(dst) / MANIFEST)


REFERENCE = 'reference.json'


def reference_outputs(path: str | Path, bag: str | Path, steps: Sequence[int], backend: str = 'torch'
                      ) -> dict[str, Any]:
    """Every member's normalised chunk on recorded steps of ``bag`` (joints + images as recorded), on ``backend``."""
    runner = load_policy(path, backend, resize=True, autocast='none')
    members = getattr(runner, 'members', [runner])
    inputs = [(i, j, im) for i, (_, _, _, j, im) in zip(steps, _recorded_at(members[0], bag, steps), strict=True)]
    return {'bag': str(bag), 'steps': [int(s) for s in steps],
            'chunks': [[m.engine(*m.graph_inputs(j, im)).tolist() for _, j, im in inputs] for m in members]}


def write_reference(path: str | Path, bag: str | Path, steps: Sequence[int] = (0, 60, 120)) -> Path:
    """Store the current code's outputs on recorded steps of ``bag`` beside an export (``reference.json``), so a
    test can tell when later code computes something else with the same files."""
    out = Path(path) / REFERENCE
    _write_json(out, reference_outputs(path, bag, steps))
    return out


def _recorded_at(runner: PolicyRunner, bag: str | Path, steps: Sequence[int]):
    from exact.data import bagio, schema

    streams = runner.config.image_streams
    topics = [schema.JOINT_STATES, *(schema.IMAGE_TOPICS[s] for s in streams)]
    ep = bagio.load_episode(bag, topics=topics, require=topics)
    for i in steps:
        if not 0 <= i < len(ep):
            raise ValueError(f'{bag}: step {i} outside its {len(ep)} steps')
        yield 'recorded', None, None, ep.joints[i], {s: ep.images[s][i] for s in streams}
