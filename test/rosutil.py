"""Helpers for tests on the real ROS graph: private contexts, node processes, waiting without sleeps."""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'install'


def node_executable(package: str, name: str) -> Path:
    """The console script colcon installed for ``package``'s node ``name`` (what ``ros2 run`` would start)."""
    path = INSTALL / package / 'lib' / package / name
    if not path.exists():
        raise FileNotFoundError(f'{path} not found: run tools/bootstrap.sh (colcon build) first')
    return path


def start_node(package: str, name: str, *ros_args: str, prefix: tuple | list = (), **popen) -> subprocess.Popen:
    """Start a node as its own process (same environment: localhost DDS, test domain); ``prefix``: its own args."""
    cmd = [str(node_executable(package, name)), *prefix]
    if ros_args:
        cmd += ['--ros-args', *ros_args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ.copy(),
                            **popen)


class RosContext:
    """A private rclpy context + executor for one test."""

    def __init__(self):
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []

    def node(self, name: str, **kwargs):
        n = rclpy.create_node(name, context=self.context, **kwargs)
        self.executor.add_node(n)
        self.nodes.append(n)
        return n

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str = 'condition') -> float:
        """Spin until ``predicate()`` holds; return the time it took; AssertionError naming ``what`` on timeout."""
        t0 = time.monotonic()
        while not predicate():
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f'timed out after {timeout} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.02)
        return time.monotonic() - t0

    def close(self):
        for n in self.nodes:
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
