"""container: several nodes in one process, sharing one executor (and so one python-can ``virtual`` bus).

    container --node exact_ros.nodes.sim_excavator:SimExcavator --node exact_ros.nodes.can_bridge:CanBridge \\
        --ros-args --params-file params/ros/sim_excavator.yaml --params-file params/ros/can_bridge.yaml

Each ``--node`` is ``module:Class`` of an rclpy Node; parameters come from the ROS arguments (params files are
keyed by node name). Lifecycle nodes whose ``autostart`` parameter is true are configured and activated
(``exact_ros.node_main.autostart``). Each node is built as a node's own main builds it (``node_main.build``): a
SIGINT while one loads stops the start at once (exit 0); one of the module's ``STARTUP_ERRORS`` (bad parameters,
a missing file: default ``ValueError``/``OSError``) is logged as ``start failed: ...`` (exit 1); the nodes built
before it are closed (a bridge's final neutral frame) and destroyed either way.

python-can's virtual bus only links the threads of one process, which is why the simulated excavator and the CAN
bridge run together here off the machine (on the machine they talk over socketcan and run as separate processes).
"""

from __future__ import annotations

import argparse
import importlib
import sys

import rclpy.logging
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from exact_ros.node_main import (
    DEFAULT_STARTUP_ERRORS,
    autostart,
    build,
    init,
    shutdown_race,
    start_exit_code,
    try_shutdown,
)


def load_class(spec: str) -> tuple[type, tuple]:
    """``module:Class`` -> (the class, its module's ``STARTUP_ERRORS``)."""
    module, _, name = spec.partition(':')
    if not name:
        raise ValueError(f'--node {spec!r}: expected module:Class')
    mod = importlib.import_module(module)
    return getattr(mod, name), getattr(mod, 'STARTUP_ERRORS', DEFAULT_STARTUP_ERRORS)


def main(args=None) -> int:
    argv = sys.argv[1:] if args is None else list(args)
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    own = argv[:len(argv) - len(ros_args)]
    parser = argparse.ArgumentParser(prog='container', description=__doc__.splitlines()[0])
    parser.add_argument('--node', action='append', required=True, help='module:Class of a node (repeat)')
    opts = parser.parse_args(own)
    classes = [load_class(s) for s in opts.node]
    init(['container', *ros_args])
    log = rclpy.logging.get_logger('container')
    executor = SingleThreadedExecutor()
    nodes = []
    rc = 0
    try:
        for cls, startup_errors in classes:
            node, exc = build(cls)
            if exc is not None:
                return start_exit_code(exc, log, startup_errors, prefix=f'{cls.__name__}: ')
            nodes.append(node)
            executor.add_node(node)
            if not autostart(node):
                rc = 1
        if rc == 0:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - a signal during spin_once: see node_main.shutdown_race
        if not shutdown_race(exc):
            raise
    finally:
        for node in reversed(nodes):
            if hasattr(node, 'close_bus'):
                node.close_bus('exit')
            executor.remove_node(node)
            node.destroy_node()
        try_shutdown()
    return rc


if __name__ == '__main__':
    raise SystemExit(main())
