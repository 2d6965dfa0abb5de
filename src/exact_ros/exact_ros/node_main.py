"""The one ``main`` of the ExACT nodes (Jazzy idiom, ros2/demos): init, build, spin, clean exit.

A node whose construction fails on bad parameters or inputs (``ValueError``, ``OSError``, a bag or CAN error...)
logs the reason and the process exits with code 1; SIGINT/SIGTERM end the spin cleanly (code 0) and ``on_exit``
(e.g. finalising a bag) still runs before the node is destroyed. :func:`autostart` is the lifecycle start of the
``can_bridge`` main and of the ``container``: a lifecycle node whose ``autostart`` parameter is true is configured
and activated at once.
"""

from __future__ import annotations

from collections.abc import Callable

import rclpy
import rclpy.logging
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node


def shutdown_race(exc: BaseException) -> bool:
    """True for rclpy's error when a signal shut the context down while the executor built its wait set.

    rclpy turns SIGINT/SIGTERM into a context shutdown; if that lands inside ``spin_once`` it surfaces as
    ``RCLError: failed to initialize wait set: the given context is not valid`` instead of
    ``ExternalShutdownException``. It is the same clean shutdown.
    """
    return type(exc).__name__ == 'RCLError' and not rclpy.ok()


def autostart(node: Node) -> bool:
    """Configure and activate ``node`` if it is a lifecycle node with a true ``autostart`` parameter.

    False (logged on the node) when configure or activate failed (activate is not tried after a failed
    configure); True when both succeeded or there was nothing to start (a plain node, ``autostart`` false: a
    lifecycle manager does it).
    """
    if not (isinstance(node, LifecycleNode) and node.has_parameter('autostart')
            and node.get_parameter('autostart').value):
        return True
    if (node.trigger_configure() != TransitionCallbackReturn.SUCCESS
            or node.trigger_activate() != TransitionCallbackReturn.SUCCESS):
        node.get_logger().error('autostart: configure/activate failed')
        return False
    return True


def run_node(factory: Callable[[], Node], name: str, args=None, startup_errors: tuple = (ValueError, OSError),
             on_exit: Callable[[Node], None] | None = None) -> int:
    """Build the node with ``factory`` and spin it until shutdown; return the process exit code."""
    rclpy.init(args=args)
    try:
        node = factory()
    except startup_errors as exc:
        rclpy.logging.get_logger(name).error(f'start failed: {exc}')
        rclpy.try_shutdown()
        return 1
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - see shutdown_race
        if not shutdown_race(exc):
            raise
    finally:
        if on_exit is not None:
            on_exit(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
