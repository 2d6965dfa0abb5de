"""exact.policy.benchmark, the one implementation of the policy benchmarks (tools/bench_policy.py is its table)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exact.policy import benchmark
from exact.policy.config import load_policy_config

ROOT = Path(__file__).resolve().parents[2]
CPU = load_policy_config(ROOT / 'params' / 'policy' / 'cpu.yaml')


def test_latency_and_training_rate_measure_the_configuration():
    fwd = benchmark.forward_latency(CPU, repeats=1)
    assert fwd['parameters'] > fwd['backbone_parameters'] > 0 and len(fwd['forward_ms']) == 3
    assert all(ms > 0 for ms in fwd['forward_ms'].values())
    step = benchmark.step_latency(CPU, (96, 128), 'none', False, steps=2, warmup=1)
    assert step['p99_ms'] >= step['p50_ms'] > 0 and step['parameters'] == fwd['parameters']
    assert step['backend'] == 'torch' and step['numerics'] == 'none'
    # onnxruntime, fed the paper's frames with the 5x area resize inside the graph, two members averaged
    ort = benchmark.step_latency(CPU, (480, 640), 'none', False, steps=2, warmup=1, members=2, backend='onnxruntime',
                                 graph_input=(480, 640), threads=1)
    assert ort['backend'] == 'onnxruntime' and ort['parameters'] == 2 * fwd['parameters'] and ort['p50_ms'] > 0
    bb = benchmark.backbone_batching(CPU.replace(image_streams=('camera', 'dig', 'dump')), repeats=1)
    assert bb['streams'] == 3 and bb['batched_ms'] > 0 and bb['per_stream_ms'] > 0
    train = benchmark.train_rate(CPU, repeats=1, warmup=0)
    assert train['batch_size'] == CPU.batch_size and train['samples_per_s'] == CPU.batch_size / train['step_s']


def test_jittered_chunks_hold_the_demonstration():
    demo = np.arange(40, dtype=float)[:, None] * np.ones((1, 4))
    chunks = benchmark.jittered_chunks(demo, 5, 0, 0.0, np.random.default_rng(0))
    assert len(chunks) == 40 and np.array_equal(chunks[3], demo[3:8])


def test_execution_study_compares_every_execution_with_act():
    rows = []
    out = benchmark.execution_study([str(ROOT / 'bags' / 'reach')], k=10, seeds=1,
                                    on_row=lambda key, r: rows.append(key))
    assert rows == list(out) and len(out) == 9
    for r in out.values():
        assert set(r) == set(benchmark.STUDY_EXECUTIONS) and r['ensemble']['below_act'] == 0.0
