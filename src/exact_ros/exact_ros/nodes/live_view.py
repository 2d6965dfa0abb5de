"""live_view: the graph in Foxglove, live (a thin wrapper of exact.io.liveview).

Serves the ROS topics of ``topics`` (default: the schema topics, ``/tf``, ``/tf_static``, ``/robot_description``,
the camera info, the preprocessed camera, ``/diagnostics``, ``/can_bridge/status``, ``/exact/action_chunk``) over
the Foxglove WebSocket protocol on ``ws://host:port`` (``host`` 127.0.0.1 by default; only loopback addresses are
accepted). Each topic is subscribed once a publisher of it appears (checked every ``discovery_period_s``), with
the publishers' QoS (best effort if any is, transient local if all are), and its serialised messages are relayed
untouched (``cdr`` with the ``ros2msg`` schema of the type, as foxglove_bridge does). A subscription that has
relayed nothing ``resubscribe_s`` after it was made, while the topic has publishers, is made again from the
publishers seen then (a publisher that came later with a QoS the first choice cannot match, e.g. volatile under a
transient-local choice, or a stale endpoint of a dead process seen first), the wait doubling each time up to a
minute; each is logged and counted (``resubscribed``). Open it in the Foxglove app
(Open connection -> Foxglove WebSocket -> ws://127.0.0.1:8765) with the layout ``params/foxglove/exact_live.json``;
from another computer, tunnel the port (``ssh -L 8765:127.0.0.1:8765 machine``).
"""

from __future__ import annotations

import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from exact.io.liveview import DEFAULT_TOPICS, LOOPBACK, LiveView, check_loopback
from exact_ros.convert import message_class, serving_qos
from exact_ros.node_main import run_node

#: (name, default, description). All read-only.
PARAMETERS: tuple[tuple[str, object, str], ...] = (
    ('host', LOOPBACK, 'address the WebSocket server binds: loopback only (127.0.0.1, ::1, localhost)'),
    ('port', 8765, 'WebSocket port [1, 65535]'),
    ('topics', list(DEFAULT_TOPICS), 'topics to serve (each once a publisher of it appears)'),
    ('discovery_period_s', 0.5, 'how often topics without a subscription look for publishers (0, 5] [s]'),
    ('resubscribe_s', 5.0, 'a subscription silent this long while its topic has publishers is made again '
     '(doubling up to 60 s) [0.5, 60] [s]'),
)
MAX_RESUBSCRIBE_S = 60.0


def check_parameters(p: dict) -> None:
    """ValueError naming the parameter if one is wrong."""
    try:
        check_loopback(p['host'])
    except ValueError as exc:
        raise ValueError(f'parameter {exc}') from exc
    if not 1 <= p['port'] <= 65535:
        raise ValueError(f"parameter port: {p['port']} must lie in [1, 65535]")
    if not 0 < p['discovery_period_s'] <= 5:
        raise ValueError(f"parameter discovery_period_s: {p['discovery_period_s']} must lie in (0, 5] [s]")
    if not 0.5 <= p['resubscribe_s'] <= MAX_RESUBSCRIBE_S:
        raise ValueError(f"parameter resubscribe_s: {p['resubscribe_s']} must lie in [0.5, {MAX_RESUBSCRIBE_S:g}] [s]")
    if not p['topics'] or any(not t.startswith('/') for t in p['topics']):
        raise ValueError(f"parameter topics: need absolute topic names, got {p['topics']}")


class LiveViewNode(Node):
    """The node; ``view`` is the core :class:`LiveView` (its ``port``, ``messages`` relayed)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('live_view', **kwargs)
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text, read_only=True))
        p = {name: self.get_parameter(name).value for name, *_ in PARAMETERS}
        check_parameters(p)
        self.view = LiveView(p['host'], p['port'])
        self._wanted = list(p['topics'])
        self.subscribed: dict[str, str] = {}
        self.relayed: dict[str, int] = {}
        self.resubscribed: dict[str, int] = {}
        self._subs: dict[str, tuple[object, float, float]] = {}  # topic -> (subscription, made at, wait)
        self._resubscribe_s = float(p['resubscribe_s'])
        self._refused: set[str] = set()
        self.create_timer(p['discovery_period_s'], self._discover)
        self.get_logger().info(f"Foxglove WebSocket on ws://{p['host']}:{self.view.port}, {len(self._wanted)} topics")
        self._discover()

    def _discover(self) -> None:
        now = time.monotonic()
        for topic in self._wanted:
            if topic in self._refused:
                continue
            if topic in self.subscribed:
                self._check_silent(topic, now)
                continue
            infos = self.get_publishers_info_by_topic(self.resolve_topic_name(topic))
            if infos:
                self._subscribe(topic, infos, now, self._resubscribe_s)

    def _subscribe(self, topic: str, infos: list, now: float, wait: float) -> None:
        """Subscribe ``topic`` with the type and a QoS every one of ``infos`` (its publishers) can serve."""
        msgtype = infos[0].topic_type
        try:
            cls = message_class(msgtype)
            self.view.add_topic(topic, msgtype)
        except ValueError as exc:
            self._refused.add(topic)
            self.get_logger().error(f'{topic}: not served: {exc}')
            return
        qos, _ = serving_qos(infos, 10)
        sub = self.create_subscription(cls, topic, self._relay(topic), qos, raw=True)
        self._subs[topic] = (sub, now, wait)
        self.subscribed[topic] = msgtype
        self.relayed.setdefault(topic, 0)

    def _check_silent(self, topic: str, now: float) -> None:
        """Make a subscription again if it relayed nothing within its wait while the topic has publishers."""
        sub, made, wait = self._subs[topic]
        if self.relayed[topic] or now - made < wait:
            return
        infos = self.get_publishers_info_by_topic(self.resolve_topic_name(topic))
        if not infos:
            return
        self.destroy_subscription(sub)
        self.resubscribed[topic] = self.resubscribed.get(topic, 0) + 1
        log = self.get_logger().warning if self.resubscribed[topic] == 1 else self.get_logger().debug
        log(f'{topic}: nothing relayed {wait:g} s after subscribing while {len(infos)} publisher(s) exist: '
            f'subscribing again ({self.resubscribed[topic]}; next wait {min(2.0 * wait, MAX_RESUBSCRIBE_S):g} s)')
        self._subscribe(topic, infos, now, min(2.0 * wait, MAX_RESUBSCRIBE_S))

    def _relay(self, topic: str):
        def relay(data: bytes) -> None:
            self.relayed[topic] += 1
            self.view.log(topic, data, self.get_clock().now().nanoseconds)
        return relay

    def destroy_node(self) -> None:
        self.view.close()
        super().destroy_node()


def main(args=None) -> int:
    return run_node(LiveViewNode, 'live_view', args, (ValueError, OSError, RuntimeError))


if __name__ == '__main__':
    raise SystemExit(main())
