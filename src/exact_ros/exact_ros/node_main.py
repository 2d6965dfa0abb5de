"""The one ``main`` of the ExACT nodes (Jazzy idiom, ros2/demos): init, build, spin, clean exit.

A node whose construction fails on bad parameters or inputs (``ValueError``, ``OSError``, a bag or CAN error...)
logs the reason and the process exits with code 1; SIGINT/SIGTERM end the spin cleanly (code 0) and ``on_exit``
(e.g. finalising a bag) still runs before the node is destroyed. :func:`autostart` is the lifecycle start of the
``can_bridge`` main and of the ``container``: a lifecycle node whose ``autostart`` parameter is true is configured
and activated at once.
"""

from __future__ import annotations

import signal
from collections.abc import Callable

import rclpy
import rclpy.logging
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node

#: the signals this process has received (SIGINT/SIGTERM), noted by :func:`init`'s handlers
SIGNALS: list[int] = []
#: True only while :func:`build` runs a node's factory: the one place SIGINT raises ``KeyboardInterrupt``
_INTERRUPTIBLE = False


def _note(signum, frame) -> None:
    """Note the signal; SIGINT raises ``KeyboardInterrupt`` (Python's default) only inside :func:`build`.

    rclpy's own handler shuts the context down from a thread of its own and calls this one when it likes: a CI run
    saw it run after the factory had already failed on the shut-down context, in the middle of the error's
    handling, so a ``KeyboardInterrupt`` raised there escaped as a traceback (exit -2). Everywhere else the context
    shutdown ends the spin (``ExternalShutdownException``), as for SIGTERM.
    """
    SIGNALS.append(signum)
    if signum == signal.SIGINT and _INTERRUPTIBLE:
        raise KeyboardInterrupt


def init(args=None) -> None:
    """``rclpy.init`` with the process's SIGINT/SIGTERM noted first (rclpy's own handlers chain to these)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _note)
    rclpy.init(args=args)


def shutting_down() -> bool:
    """True once a shutdown began: a signal arrived (see :func:`init`) or the default context is shut down."""
    return bool(SIGNALS) or not rclpy.ok()


def shutdown_race(exc: BaseException) -> bool:
    """True for an error that is part of a shutdown: raised out of ``spin`` after a signal or context shutdown.

    rclpy turns SIGINT/SIGTERM into a context shutdown from a thread of its own, while the main thread may be in a
    callback or building the executor's wait set: then the spin ends with whatever that step raised
    (``RCLError: failed to initialize wait set: the given context is not valid``, a publish on the invalid
    context, an exception chained to the ``KeyboardInterrupt``...) instead of ``ExternalShutdownException``. It is
    the same clean shutdown; an error while nothing is shutting down is not.
    """
    return isinstance(exc, Exception) and shutting_down()


def try_shutdown() -> None:
    """``rclpy.try_shutdown`` that loses the race with rclpy's signal thread quietly.

    On SIGINT the main thread may reach its shutdown while rclpy's own thread is shutting the same context down:
    ``try_shutdown`` saw it valid, then ``rcl_shutdown`` says it was already called (``RCLError``). That is the
    shutdown done, not an error; the cause of a CI run's ``act_policy`` exit code 1.
    """
    try:
        rclpy.try_shutdown()
    except Exception as exc:  # noqa: BLE001 - RCLError: 'rcl_shutdown already called on the given context'
        if not (type(exc).__name__ == 'RCLError' and not rclpy.ok()):
            raise


def build(factory: Callable[[], object]) -> tuple[object | None, BaseException | None]:
    """``(factory(), None)``, or ``(None, error)`` when it raised; SIGINT interrupts it as Python's default does.

    A ``KeyboardInterrupt`` is the error when SIGINT arrived while the factory ran (a policy loading); once this
    returns, no signal raises again (see :func:`_note`), so the caller handles the error without a second one
    arriving in the middle of it.
    """
    global _INTERRUPTIBLE
    _INTERRUPTIBLE = True
    try:
        try:
            return factory(), None
        finally:
            _INTERRUPTIBLE = False
    except BaseException as exc:  # noqa: BLE001 - KeyboardInterrupt too (it may even land in the finally above)
        _INTERRUPTIBLE = False
        return None, exc


def stopped_while_starting(exc: BaseException) -> bool:
    """True for a :func:`build` error that is a signal, not a failure: the ``KeyboardInterrupt``, or a shutdown race.

    Ask before :func:`try_shutdown` (after it, nothing is ``rclpy.ok()``).
    """
    return isinstance(exc, KeyboardInterrupt) or shutdown_race(exc)


#: what a node raises for bad input at construction when it does not say (a node module's ``STARTUP_ERRORS``)
DEFAULT_STARTUP_ERRORS = (ValueError, OSError)


def start_exit_code(exc: BaseException, log, startup_errors: tuple = DEFAULT_STARTUP_ERRORS, prefix: str = '') -> int:
    """The exit code of a node :func:`build` could not build: 0 when a signal stopped the start (logged as info),
    1 for one of ``startup_errors`` (logged as ``start failed: ...``); any other error is raised: a bug, not bad
    input. Ask before :func:`try_shutdown` (see :func:`stopped_while_starting`)."""
    if stopped_while_starting(exc):
        log.info(f'{prefix}stopped while starting ({type(exc).__name__}: {exc})')
        return 0
    if not isinstance(exc, startup_errors):
        raise exc
    log.error(f'{prefix}start failed: {exc}')
    return 1


def start(factory: Callable[[], object], log, startup_errors: tuple = DEFAULT_STARTUP_ERRORS
          ) -> tuple[object | None, int | None]:
    """:func:`build` the node: ``(node, None)``, or ``(None, exit code)`` (:func:`start_exit_code`) with the context
    shut down."""
    node, exc = build(factory)
    if exc is None:
        return node, None
    try:
        return None, start_exit_code(exc, log, startup_errors)
    finally:
        try_shutdown()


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


def run_node(factory: Callable[[], Node], name: str, args=None, startup_errors: tuple = DEFAULT_STARTUP_ERRORS,
             on_exit: Callable[[Node], None] | None = None) -> int:
    """Build the node with ``factory`` and spin it until shutdown; return the process exit code.

    0 after a clean shutdown, also when the shutdown raced a callback (:func:`shutdown_race`, logged); 1 when the
    node could not start, or when spinning raised while nothing was shutting down (logged with the error).
    """
    init(args)
    log = rclpy.logging.get_logger(name)
    node, rc = start(factory, log, startup_errors)
    if node is None:
        return rc
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - see shutdown_race
        if not shutdown_race(exc):
            raise
        log.info(f'shutdown raced a callback ({type(exc).__name__}: {exc}): clean exit')
    finally:
        _close(node, on_exit, log)
    return 0


def _close(node: Node, on_exit: Callable[[Node], None] | None, log) -> None:
    """``on_exit`` then destroy the node; an error in either during a shutdown is logged, not raised."""
    for what, step in (('on_exit', on_exit), ('destroy_node', lambda n: n.destroy_node())):
        if step is None:
            continue
        try:
            step(node)
        except Exception as exc:  # noqa: BLE001 - see shutdown_race
            if not shutting_down():
                raise
            log.warning(f'{what} during shutdown: {type(exc).__name__}: {exc}')
    try_shutdown()
