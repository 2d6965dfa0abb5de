"""Inference engines of the ACT policy: the graph they run, torch eager and onnxruntime, and the numeric mode.

    graph = PolicyGraph(model, input_hw=(480, 640))         # area resize to the model's size inside the graph
    engine = TorchEngine(graph, device='cpu', autocast='auto')   # or OnnxEngine(onnx_bytes(graph), threads=1)
    chunk = engine(state, pixels)                           # normalised (1, S), (1, N, 3, H, W) -> (K, A) float64

Every engine computes the same function, :class:`PolicyGraph`: normalised joint state and normalised images in,
the normalised action chunk out (z = 0, the CVAE prior mean). Normalisation and valve decoding stay outside (in
``exact.policy.inference.PolicyRunner``, and as numbers in an export's ``policy.json``), so the engines are
interchangeable and compared in normalised units. torch is the reference.

Numeric mode (``inference_autocast``): 'none' (fp32), 'bfloat16' (torch autocast) or 'auto', resolved once per
engine by :func:`resolve_autocast`: bf16 only where the hardware has it natively (CPU flags ``amx_bf16`` or
``avx512_bf16``; a CUDA device that supports bf16) *and* a quick timing of both modes on the real graph shows it
faster; fp32 everywhere else. On a CPU without those units bf16 runs emulated, several times slower than fp32
(measured 6x on an AMD EPYC without AVX-512), so no numeric mode is hard-coded.
"""

from __future__ import annotations

import collections
import contextlib
import hashlib
import io
import logging
import time
from pathlib import Path
from typing import Protocol

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812 (torch's convention)
from torch import nn

from exact.policy.model.act import ACT

LOG = logging.getLogger('exact.policy.runtime')

#: Engines by name: torch (eager, the reference) and onnxruntime (an ONNX export of the same graph).
BACKENDS: tuple[str, ...] = ('torch', 'onnxruntime')
#: Numeric modes of the torch engine ('auto' is resolved to one of the other two).
NUMERICS: tuple[str, ...] = ('auto', 'none', 'bfloat16')
#: ONNX opset of exports.
OPSET = 18


class Engine(Protocol):
    """A forward pass of :class:`PolicyGraph`: normalised state (1, S) and images (1, N, 3, H, W) float32 ->
    normalised chunk (K, A) float64."""

    name: str
    numerics: str

    def __call__(self, state: np.ndarray, images: np.ndarray) -> np.ndarray: ...


class PolicyGraph(nn.Module):
    """The function every engine runs: ``(state, images) -> model(state, resize(images)).actions``.

    Args:
        model: A trained ACT in eval mode.
        input_hw: Size of the images fed (default the model's). Another size is area-resized inside the graph to
            the model's ``image_height x image_width``; it must be a whole multiple of it (mean pooling, which is
            area interpolation for whole factors and exports to ONNX as one AveragePool).
    """

    def __init__(self, model: ACT, input_hw: tuple[int, int] | None = None) -> None:
        super().__init__()
        cfg = model.config
        self.model = model
        self.model_hw = (cfg.image_height, cfg.image_width)
        self.input_hw = tuple(input_hw) if input_hw is not None else self.model_hw
        fy, ry = divmod(self.input_hw[0], self.model_hw[0])
        fx, rx = divmod(self.input_hw[1], self.model_hw[1])
        if ry or rx or fy < 1 or fy != fx:
            raise ValueError(f'input size {self.input_hw[0]}x{self.input_hw[1]}: must be the model\'s '
                             f'{self.model_hw[0]}x{self.model_hw[1]} times one whole factor (in-graph area resize)')
        self.factor = fy

    def forward(self, state: torch.Tensor, images: torch.Tensor) -> torch.Tensor:
        if self.factor > 1:
            b, n = images.shape[:2]
            pooled = F.avg_pool2d(images.flatten(0, 1), self.factor)  # (B*N, 3, h, w): area resize
            images = pooled.reshape(b, n, *pooled.shape[1:])
        return self.model(state, images).actions  # (B, K, A) normalised


def example_inputs(graph: PolicyGraph, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Random normalised inputs of the graph's shapes (batch 1), for exports, checks and timing."""
    cfg = graph.model.config
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(1, cfg.state_input_dim, generator=g),
            torch.randn(1, cfg.num_streams, 3, *graph.input_hw, generator=g))


# --- numeric mode --------------------------------------------------------------------------------------------

def cpu_flags() -> set[str]:
    """The CPU's feature flags (``/proc/cpuinfo``; empty where it cannot be read)."""
    try:
        text = Path('/proc/cpuinfo').read_text()
    except OSError:
        return set()
    line = next((ln for ln in text.splitlines() if ln.startswith(('flags', 'Features'))), '')
    return set(line.split(':', 1)[-1].split())


def native_bf16(device: torch.device) -> tuple[bool, str]:
    """Whether ``device`` computes bf16 natively, and why (the flag or the CUDA capability)."""
    if device.type == 'cuda':
        ok = torch.cuda.is_available() and torch.cuda.is_bf16_supported()
        return ok, 'CUDA bf16 ' + ('supported' if ok else 'not supported')
    flags = cpu_flags()
    have = sorted(flags & {'amx_bf16', 'avx512_bf16'})
    if have:
        return True, 'CPU has ' + ', '.join(have)
    return False, 'CPU has neither amx_bf16 nor avx512_bf16 (bf16 would run emulated)'


#: bf16 is chosen by 'auto' only when its forward takes less than this share of fp32's
BF16_MARGIN = 0.8


def resolve_autocast(requested: str, graph: PolicyGraph, device: torch.device, channels_last: bool = False,
                     repeats: int = 3) -> tuple[str, str]:
    """``requested`` ('auto', 'none', 'bfloat16') -> (mode, reason). 'auto': 'bfloat16' only if the device has
    native bf16 and a timing of both modes (after one warm-up each, median of ``repeats``) finds it faster by
    ``BF16_MARGIN``: where the two time alike (small models, a few ms), a coin flip of the timing must not decide
    the numerics (a CI run once got bf16 for a 1 ms model and 3 significant digits in a test)."""
    if requested not in NUMERICS:
        raise ValueError(f'inference_autocast: {requested!r} is not one of {list(NUMERICS)}')
    if requested != 'auto':
        return requested, 'as configured'
    native, why = native_bf16(device)
    if not native:
        return 'none', f'auto: fp32 ({why})'
    state, images = (t.to(device) for t in example_inputs(graph))
    times = {}
    for mode in ('none', 'bfloat16'):
        engine = TorchEngine(graph, device, mode, channels_last)
        engine(state, images)
        times[mode] = float(np.median([_timed(engine, state, images) for _ in range(repeats)]))
    mode = 'bfloat16' if times['bfloat16'] < BF16_MARGIN * times['none'] else 'none'
    return mode, (f'auto: {"bf16" if mode == "bfloat16" else "fp32"} ({why}; forward fp32 '
                  f'{1e3 * times["none"]:.1f} ms, bf16 {1e3 * times["bfloat16"]:.1f} ms)')


def _timed(engine: Engine, state, images) -> float:
    start = time.perf_counter()
    engine(state, images)
    return time.perf_counter() - start


# --- engines -------------------------------------------------------------------------------------------------

class TorchEngine:
    """torch eager (the reference): no_grad, eval mode, optional bf16 autocast and channels-last backbone."""

    name = 'torch'

    def __init__(self, graph: PolicyGraph, device: str | torch.device = 'cpu', autocast: str = 'none',
                 channels_last: bool = False) -> None:
        self.device = torch.device(device)
        self.graph = graph.to(self.device).eval()
        self.graph.model.set_channels_last(channels_last)
        self.channels_last = channels_last
        self.numerics, self.reason = resolve_autocast(autocast, self.graph, self.device, channels_last)
        self.input_hw = self.graph.input_hw

    def __call__(self, state, images) -> np.ndarray:
        state = torch.as_tensor(state, dtype=torch.float32).to(self.device)
        images = torch.as_tensor(images, dtype=torch.float32).to(self.device)
        if self.numerics == 'bfloat16':
            ctx = torch.autocast(device_type=self.device.type, dtype=torch.bfloat16)
        else:
            ctx = contextlib.nullcontext()
        with torch.no_grad(), ctx:
            out = self.graph(state, images)
        return out[0].to('cpu', torch.float64).numpy()


#: In-process exports by :func:`graph_digest`, newest last (an evaluation builds the same members' engines for
#: its offline and closed-loop stages, a pretest for every row: each export costs ~10 s of a core)
_EXPORTS: collections.OrderedDict[str, bytes] = collections.OrderedDict()
#: Most exports kept (a few MB each)
EXPORT_CACHE_SIZE = 8


def graph_digest(graph: PolicyGraph, optimize: bool) -> str:
    """SHA-256 of what an export depends on: the model's class and configuration, the input size, the export
    options and every parameter and buffer, byte for byte."""
    h = hashlib.sha256(repr((type(graph.model).__qualname__, graph.model.config, graph.input_hw, optimize,
                             OPSET, torch.__version__)).encode())
    for name, tensor in graph.state_dict().items():
        t = tensor.detach().to('cpu').contiguous()
        h.update(f'{name}:{t.dtype}:{tuple(t.shape)}'.encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    return h.hexdigest()


def onnx_bytes(graph: PolicyGraph, optimize: bool = True, cache: bool = True) -> bytes:
    """The graph as an ONNX model (opset :data:`OPSET`, batch 1, inputs 'state' and 'images', output 'actions').

    ``optimize``: torch.onnx's graph optimisation (constant folding: a ~25 % smaller file; the export takes ~4x
    longer, ~25 s for cpu.yaml on 2 cores). onnxruntime optimises the graph again when it loads it, so in-memory
    exports skip it. ``cache``: reuse this process's export of an identical graph (:func:`graph_digest`; the
    weights are compared byte for byte, so a changed model is exported anew).
    """
    key = graph_digest(graph, optimize) if cache else None
    if key is not None and key in _EXPORTS:
        _EXPORTS.move_to_end(key)
        return _EXPORTS[key]
    data = _export(graph, optimize)
    if key is not None:
        _EXPORTS[key] = data
        while len(_EXPORTS) > EXPORT_CACHE_SIZE:
            _EXPORTS.popitem(last=False)
    return data


def _export(graph: PolicyGraph, optimize: bool) -> bytes:
    """torch.onnx's export of ``graph`` (:func:`onnx_bytes`)."""
    graph = graph.to('cpu').eval()
    graph.model.set_channels_last(False)
    with warnings_quiet():
        program = torch.onnx.export(graph, example_inputs(graph), input_names=['state', 'images'],
                                    output_names=['actions'], opset_version=OPSET, dynamo=True, verbose=False,
                                    optimize=optimize)
    return program.model_proto.SerializeToString()


@contextlib.contextmanager
def warnings_quiet():
    """torch.onnx's exporter prints progress and warnings on stdout / logging; keep them out of ours."""
    import warnings

    onnx_log = logging.getLogger('torch.onnx')
    level = onnx_log.level
    onnx_log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter('ignore')
            yield
    finally:
        onnx_log.setLevel(level)


class OnnxEngine:
    """onnxruntime on the CPU execution provider (all graph optimisations, ``threads`` intra-op threads)."""

    name = 'onnxruntime'
    numerics = 'none'

    def __init__(self, model: bytes | str | Path, threads: int | None = None, where: str = 'onnx model') -> None:
        try:
            import onnxruntime as ort
        except ImportError as exc:  # pragma: no cover - a pinned dependency
            raise RuntimeError(f'backend onnxruntime: the onnxruntime package is not installed ({exc})') from exc
        options = ort.SessionOptions()
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        options.log_severity_level = 3
        if threads:
            options.intra_op_num_threads = int(threads)
            options.inter_op_num_threads = 1
        # no busy-waiting between runs: the members of an average (one session each) and torch share the cores,
        # and spinning pools starve each other (3 members ran 2x slower than torch with it on a 2-core EPYC)
        options.add_session_config_entry('session.intra_op.allow_spinning', '0')
        options.add_session_config_entry('session.inter_op.allow_spinning', '0')
        source = model if isinstance(model, bytes) else str(model)
        try:
            self.session = ort.InferenceSession(source, options, providers=['CPUExecutionProvider'])
        except Exception as exc:  # onnxruntime raises its own exception types for bad files
            raise ValueError(f'{where}: onnxruntime cannot load it: {exc}') from exc
        names = [i.name for i in self.session.get_inputs()]
        if names != ['state', 'images']:
            raise ValueError(f'{where}: expected inputs [\'state\', \'images\'], got {names}')
        self.input_shapes = {i.name: tuple(i.shape) for i in self.session.get_inputs()}
        self.input_hw = tuple(self.input_shapes['images'][-2:])
        self.reason = f'onnxruntime {ort.__version__} CPU, fp32, {threads or "default"} threads'

    def __call__(self, state, images) -> np.ndarray:
        feed = {'state': np.ascontiguousarray(_numpy(state), dtype=np.float32),
                'images': np.ascontiguousarray(_numpy(images), dtype=np.float32)}
        for name, arr in feed.items():
            if arr.shape != self.input_shapes[name]:
                raise ValueError(f'{name}: the ONNX graph expects {self.input_shapes[name]}, got {arr.shape}')
        return self.session.run(['actions'], feed)[0][0].astype(np.float64)


def _numpy(x) -> np.ndarray:
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


def build_engine(backend: str, graph: PolicyGraph, device: str | torch.device = 'cpu', autocast: str = 'none',
                 channels_last: bool = False, threads: int | None = None) -> Engine:
    """An engine of ``backend`` for ``graph`` (onnxruntime: exported in memory now, a few seconds)."""
    if backend == 'torch':
        return TorchEngine(graph, device, autocast, channels_last)
    if backend == 'onnxruntime':
        if torch.device(device).type != 'cpu':
            raise ValueError(f'backend onnxruntime: runs on the CPU here, not device {device!r} (use backend torch)')
        return OnnxEngine(onnx_bytes(graph, optimize=False), threads, where='in-memory export')
    raise ValueError(f'backend: {backend!r} is not one of {list(BACKENDS)}')
