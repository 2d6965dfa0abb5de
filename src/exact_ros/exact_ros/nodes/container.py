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

from exact_ros.node_main import autostart, build, init, shutdown_race, stopped_while_starting, try_shutdown

#: what a node module raises for bad input at construction when it does not say (``STARTUP_ERRORS``)
DEFAULT_STARTUP_ERRORS = (ValueError, OSError)


def load_class(spec: str) -> tuple[type, tuple]:
    """``module:Class`` -> (the class, its module's ``STARTUP_ERRORS``)."""
    module, _, name = spec.partition(':')
    if not name:
        raise ValueError(f'--node {spec!r}: expected module:Class')
    mod = importlib.import_module(module)
    return getattr(mod, name), getattr(mod, 'STARTUP_ERRORS', DEFAULT_STARTUP_ERRORS)


def failed_start(cls: type, exc: BaseException, startup_errors: tuple, log) -> int:
    """The exit code of a node that :func:`build` could not build: 0 for a signal, 1 for bad input; a bug raises."""
    if stopped_while_starting(exc):
        log.info(f'{cls.__name__}: stopped while starting ({type(exc).__name__}: {exc})')
        return 0
    if not isinstance(exc, startup_errors):
        raise exc
    log.error(f'{cls.__name__}: start failed: {exc}')
    return 1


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
                return failed_start(cls, exc, startup_errors, log)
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
