"""/diagnostics of the nodes: one ``diagnostic_msgs/DiagnosticArray`` per period with the node's status.

rqt_robot_monitor, Foxglove's diagnostics panels and ``diagnostic_aggregator`` read ``/diagnostics``; the nodes'
own topics (``BridgeStatus``, ``~/status``) stay for plots. A node gives a ``report()`` returning
(level, message, key/values); :class:`Diagnostics` publishes it every ``period_s`` on the node clock.
"""

from __future__ import annotations

from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

OK, WARN, ERROR, STALE = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR, DiagnosticStatus.STALE
TOPIC = '/diagnostics'


def diagnostic_array(name: str, hardware_id: str, level: bytes, message: str, values: dict, stamp) -> DiagnosticArray:
    """A DiagnosticArray with one status; ``values`` become key/values (str of each value)."""
    st = DiagnosticStatus(level=level, name=name, hardware_id=hardware_id, message=message,
                          values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])
    msg = DiagnosticArray(status=[st])
    msg.header.stamp = stamp
    return msg


class Diagnostics:
    """Publishes ``report()`` = (level, message, values) of ``node`` on /diagnostics every ``period_s`` [s]."""

    def __init__(self, node: Node, what: str, hardware_id: str,
                 report: Callable[[], tuple[bytes, str, dict]], period_s: float = 1.0) -> None:
        self._node, self._report = node, report
        self.name = f'{node.get_fully_qualified_name().lstrip("/")}: {what}'
        self.hardware_id = hardware_id
        self._pub = node.create_publisher(DiagnosticArray, TOPIC, 10)
        self.timer = node.create_timer(period_s, self.publish)

    def publish(self) -> None:
        level, message, values = self._report()
        self._pub.publish(diagnostic_array(self.name, self.hardware_id, level, message, values,
                                           self._node.get_clock().now().to_msg()))


class Counts:
    """Counters of a node between two reports: ``delta(name, value)`` is the increase since the last report."""

    def __init__(self) -> None:
        self._last: dict[str, int] = {}

    def delta(self, name: str, value: int) -> int:
        d = value - self._last.get(name, 0)
        self._last[name] = value
        return d
