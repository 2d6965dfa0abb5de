"""Bring up a graph of ExACT nodes as processes, without ROS 2 launch (not installable from PyPI).

A graph is a YAML file (``params/graphs/*.yaml``; the one definition of a graph: ``exact_ros.demo``, the tests and
``launch/reach_sim.launch.py`` all read it)::

    processes:
      - name: policy                      # a label for the logs
        executable: act_policy            # console script of exact_ros (lib/exact_ros/ of its install)
        params: [ros/act_policy.yaml]     # relative: in the params/ folder (exact.resources), else absolute
        args: {checkpoint: runs/reach/best.pt}    # -p name:=value overrides
      - name: machine                     # several nodes in one process (shared virtual CAN bus)
        nodes: [exact_ros.nodes.sim_excavator:SimExcavator, exact_ros.nodes.can_bridge:CanBridge]
        params: [ros/sim_excavator.yaml, ros/can_bridge.yaml]
        args: {sim_excavator: {command_source: can, rc_mode: on_ready}}

:class:`Graph` starts every process with the environment of the workspace (DDS on loopback only, the domain
given), prefixes and collects their output, and stops them all (SIGINT, then SIGTERM, then SIGKILL) when one dies
or on exit. Executables and params are found through the ament index and :mod:`exact.resources`, so a graph runs
from the checkout and from a plain install alike. :meth:`ProcessSpec.launch_node` gives the same process as the
arguments of a ROS 2 launch ``Node`` (what the launch file does with the graph).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from exact.resources import params_dir

#: The package whose console scripts the graphs start.
PACKAGE = 'exact_ros'


def find_root() -> Path:
    """The repository root (holds params/): EXACT_ROOT, else found from this file or the working directory."""
    for cand in (os.environ.get('EXACT_ROOT'), Path(__file__).resolve(), Path.cwd()):
        if not cand:
            continue
        for p in [Path(cand), *Path(cand).parents]:
            if (p / 'params' / 'ros').is_dir() and (p / 'install').is_dir():
                return p
    raise FileNotFoundError('repository root with params/ros and install/ not found: set EXACT_ROOT')


def executable_path(name: str) -> Path:
    """``lib/exact_ros/NAME`` of the exact_ros install found in the ament index (what ``ros2 run`` starts)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        path = Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE / name
    except PackageNotFoundError as exc:
        raise FileNotFoundError(f'{PACKAGE} is not in the ament index (AMENT_PREFIX_PATH): source its install '
                                f'(tools/env.sh) or build it (tools/bootstrap.sh)') from exc
    if not path.exists():
        raise FileNotFoundError(f'{path}: no executable {name!r} in the {PACKAGE} install')
    return path


def graph_path(graph: str | Path) -> Path:
    """A graph file: a name (``reach_sim``) in ``params/graphs/``, or a path to a YAML file."""
    path = Path(graph)
    if path.suffix not in ('.yaml', '.yml'):
        path = params_dir() / 'graphs' / f'{graph}.yaml'
    if not path.is_file():
        known = sorted(f.stem for f in (params_dir() / 'graphs').glob('*.yaml'))
        raise FileNotFoundError(f'graph {graph}: {path} not found (shipped graphs: {known})')
    return path


def _param_args(args: dict, node: str | None = None) -> list[str]:
    out = []
    for k, v in args.items():
        if isinstance(v, dict):
            out += _param_args(v, k)
            continue
        val = yaml.safe_dump(v, default_flow_style=True).strip().removesuffix('...').strip()
        out += ['-p', f'{node}:{k}:={val}' if node else f'{k}:={val}']
    return out


@dataclass
class ProcessSpec:
    """One process of a graph: an exact_ros executable, or a ``container`` of ``nodes``, with its parameters."""

    name: str
    executable: str | None = None
    nodes: list[str] = field(default_factory=list)
    params: list[str] = field(default_factory=list)
    args: dict = field(default_factory=dict)
    remap: dict = field(default_factory=dict)

    @property
    def program(self) -> str:
        """The console script: ``container`` for a process of several nodes."""
        if self.nodes:
            return 'container'
        if not self.executable:
            raise ValueError(f'process {self.name}: give executable or nodes')
        return self.executable

    def program_args(self) -> list[str]:
        """The arguments before ``--ros-args`` (the container's ``--node`` list)."""
        return [a for n in self.nodes for a in ('--node', n)]

    def ros_arguments(self) -> list[str]:
        """The ROS arguments: params files (checked to exist), ``-p`` overrides, ``-r`` remappings."""
        ros = []
        for p in self.params:
            path = Path(p)
            if not path.is_file():
                raise FileNotFoundError(f'process {self.name}: params file {path} not found')
            ros += ['--params-file', str(path)]
        ros += _param_args(self.args)
        for a, b in self.remap.items():
            ros += ['-r', f'{a}:={b}']
        return ros

    def command(self) -> list[str]:
        """The command line of the process."""
        return [str(executable_path(self.program)), *self.program_args(), '--ros-args', *self.ros_arguments()]

    def launch_node(self) -> dict:
        """Keyword arguments of ``launch_ros.actions.Node`` for the same process (no ``name``: in a container
        it would rename every node)."""
        return {'package': PACKAGE, 'executable': self.program, 'arguments': self.program_args(),
                'ros_arguments': self.ros_arguments(), 'output': 'screen'}


def load_graph(path: str | Path, overrides: dict | None = None, params: str | Path | None = None) \
        -> list[ProcessSpec]:
    """Process specs of a graph file (or a name, see :func:`graph_path`); ``overrides``: process name -> args
    merged into its ``args``; ``params``: the folder relative params files are in (default
    :func:`exact.resources.params_dir`)."""
    path = graph_path(path)
    data = yaml.safe_load(path.read_text()) or {}
    base = Path(params) if params is not None else params_dir()
    specs = []
    for i, d in enumerate(data.get('processes') or []):
        try:
            spec = ProcessSpec(**d)
        except TypeError as exc:
            raise ValueError(f'{path}: processes[{i}]: {exc}') from exc
        spec.params = [str(p if Path(p).is_absolute() else base / p) for p in spec.params]
        for k, v in (overrides or {}).get(spec.name, {}).items():
            if isinstance(v, dict):
                spec.args.setdefault(k, {}).update(v)
            else:
                spec.args[k] = v
        specs.append(spec)
    if not specs:
        raise ValueError(f'{path}: no processes')
    return specs


class Graph:
    """Running processes of a graph (a context manager)."""

    def __init__(self, specs: list[ProcessSpec], domain_id: int | None = None, root: Path | None = None,
                 echo: bool = True, log_dir: Path | None = None) -> None:
        self.specs = specs
        self.root = root or Path.cwd()  # the processes' working directory
        self.env = os.environ.copy()
        self.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # DDS never leaves this machine
        if domain_id is not None:
            self.env['ROS_DOMAIN_ID'] = str(domain_id)
        self.env.setdefault('ROS_DOMAIN_ID', '42')
        self.env['PYTHONUNBUFFERED'] = '1'
        self.echo = echo
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}
        self.output: dict[str, deque[str]] = {}
        self._threads: list[threading.Thread] = []

    def start(self) -> Graph:
        for spec in self.specs:
            cmd = spec.command()
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=self.env,
                                    cwd=self.root, start_new_session=True)
            self.procs[spec.name] = proc
            self.output[spec.name] = deque(maxlen=2000)
            t = threading.Thread(target=self._pump, args=(spec.name, proc), daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def _pump(self, name: str, proc: subprocess.Popen) -> None:
        log = open(self.log_dir / f'{name}.log', 'w') if self.log_dir else None
        for line in proc.stdout:
            self.output[name].append(line.rstrip())
            if log:
                log.write(line)
            if self.echo:
                sys.stdout.write(f'[{name}] {line}')
        if log:
            log.close()

    def dead(self) -> dict[str, int]:
        """Processes that have exited: name -> return code."""
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def stop(self, timeout: float = 10.0) -> dict[str, int]:
        """SIGINT every process, then SIGTERM, then SIGKILL; return codes."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            alive = [p for p in self.procs.values() if p.poll() is None]
            if not alive:
                break
            for p in alive:
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass
            end = time.monotonic() + wait
            for p in alive:
                try:
                    p.wait(max(0.0, end - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for t in self._threads:
            t.join(timeout=2.0)
        return {n: p.returncode for n, p in self.procs.items()}

    def __enter__(self) -> Graph:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
