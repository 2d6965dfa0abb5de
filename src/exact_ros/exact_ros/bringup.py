"""Bring up a graph of ExACT nodes as processes, without ROS 2 launch (not installable from PyPI).

A graph is a YAML file (``params/graphs/*.yaml``)::

    processes:
      - name: policy                      # a label for the logs
        executable: act_policy            # console script of exact_ros (install/exact_ros/lib/exact_ros/...)
        params: [params/ros/act_policy.yaml]
        args: {checkpoint: runs/reach/best.pt}    # -p name:=value overrides
      - name: machine                     # several nodes in one process (shared virtual CAN bus)
        nodes: [exact_ros.nodes.sim_excavator:SimExcavator, exact_ros.nodes.can_bridge:CanBridge]
        params: [params/ros/sim_excavator.yaml, params/ros/can_bridge.yaml]
        args: {sim_excavator: {command_source: can, rc_mode: on_ready}}

:class:`Graph` starts every process with the environment of the workspace (DDS on loopback only, the domain
given), prefixes and collects their output, and stops them all (SIGINT, then SIGTERM, then SIGKILL) when one dies
or on exit. The same graph exists as a ROS 2 launch file in ``launch/`` for machines that have ``ros2 launch``.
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


def find_root() -> Path:
    """The repository root (holds params/): EXACT_ROOT, else found from this file or the working directory."""
    for cand in (os.environ.get('EXACT_ROOT'), Path(__file__).resolve(), Path.cwd()):
        if not cand:
            continue
        for p in [Path(cand), *Path(cand).parents]:
            if (p / 'params' / 'ros').is_dir() and (p / 'install').is_dir():
                return p
    raise FileNotFoundError('repository root with params/ros and install/ not found: set EXACT_ROOT')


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
    name: str
    executable: str | None = None
    nodes: list[str] = field(default_factory=list)
    params: list[str] = field(default_factory=list)
    args: dict = field(default_factory=dict)
    remap: dict = field(default_factory=dict)

    def command(self, root: Path) -> list[str]:
        lib = root / 'install' / 'exact_ros' / 'lib' / 'exact_ros'
        if self.nodes:
            cmd = [str(lib / 'container')]
            for n in self.nodes:
                cmd += ['--node', n]
        elif self.executable:
            cmd = [str(lib / self.executable)]
        else:
            raise ValueError(f'process {self.name}: give executable or nodes')
        ros = ['--ros-args']
        for p in self.params:
            path = Path(p) if Path(p).is_absolute() else root / p
            if not path.is_file():
                raise FileNotFoundError(f'process {self.name}: params file {path} not found')
            ros += ['--params-file', str(path)]
        ros += _param_args(self.args)
        for a, b in self.remap.items():
            ros += ['-r', f'{a}:={b}']
        return cmd + ros


def load_graph(path: str | Path, overrides: dict | None = None) -> list[ProcessSpec]:
    """Process specs of a graph file; ``overrides``: process name -> args merged into its ``args``."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    specs = []
    for i, d in enumerate(data.get('processes', [])):
        try:
            spec = ProcessSpec(**d)
        except TypeError as exc:
            raise ValueError(f'{path}: processes[{i}]: {exc}') from exc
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
        self.root = root or find_root()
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
            cmd = spec.command(self.root)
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
