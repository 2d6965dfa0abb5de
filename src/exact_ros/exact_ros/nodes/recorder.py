"""recorder: record the schema topics of a live graph into one episode bag (a thin wrapper of exact.io.recording).

Each topic of ``topics`` (default: every topic of ``exact.data.schema.TOPICS``; others as ``/topic=pkg/msg/Type``)
is subscribed once a publisher of it appears (checked every ``discovery_period_s``), with the publishers' QoS:
reliable if all of them are reliable, else best effort (a reliable subscription would not hear a best-effort
publisher; the subscription is downgraded if such a publisher joins later), and transient local if all of them
are (``/tf_static``: its one message, sent before the recorder started, still arrives). With ``record_tf``
(default) ``/tf`` and ``/tf_static`` are recorded too, so the sensor frames (``lidar``, ``camera_front``) of a bag
resolve to ``base_link`` and ``map``. Messages are written as received,
serialised bytes untouched (``StreamingBagWriter.write_raw``), log time = receive time on the node clock, header
stamps as sent: a normal schema bag (rosbag2 format 9, MCAP) that ``exact train`` and ``bagio.load_episode`` read
as it is. Topics that never had a publisher are absent from the bag.

Crash safety: every ``flush_period_s`` (0.5 s) the pending MCAP chunk is closed and handed to the OS. SIGINT or
SIGTERM finalises the bag normally. After SIGKILL (or a power cut, with ``fsync``) the folder holds an unfinished
MCAP without metadata.yaml: ``python -m exact.io.recording recover BAG`` rebuilds the bag with everything up to the
last flush (<= flush_period_s + one callback before the kill). The recorder refuses to start on such a folder.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import rclpy
import rclpy.logging
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from exact.data import schema
from exact.data.bagio import BagError
from exact.io.recording import StreamingBagWriter, parse_topics, unfinished_mcap
from exact_ros.convert import message_class, serving_qos
from exact_ros.node_main import run_node

#: (name, default, description with units). All read-only.
PARAMETERS: tuple[tuple[str, object, str], ...] = (
    ('output', '', 'the bag folder to write (one episode)'),
    ('topics', list(schema.TOPICS), 'topics to record: schema topics, or /topic=pkg/msg/Type'),
    ('overwrite', False, 'replace an existing finished bag at output'),
    ('flush_period_s', 0.5, 'pending data reaches the file this often: at most this is lost to SIGKILL (0, 1] [s]'),
    ('fsync', False, 'also fsync at each flush (survives a power cut, costs disk latency)'),
    ('discovery_period_s', 0.2, 'how often topics without a subscription look for publishers (0, 5] [s]'),
    ('qos_depth', 100, 'history depth of the subscriptions'),
    ('record_tf', True, 'also record /tf and /tf_static (tf2_msgs/TFMessage)'),
)


def check_parameters(p: dict) -> dict[str, str]:
    """topic -> type of parameter values ``p``; ValueError naming the parameter if one is wrong."""
    if not p['output']:
        raise ValueError('parameter output: give the bag folder to write (-p output:=PATH)')
    for name, hi in (('flush_period_s', 1.0), ('discovery_period_s', 5.0)):
        if not 0 < p[name] <= hi:
            raise ValueError(f'parameter {name}: {p[name]} must lie in (0, {hi}] [s]')
    if p['qos_depth'] < 1:
        raise ValueError(f"parameter qos_depth: {p['qos_depth']} must be >= 1")
    try:
        topics = parse_topics(p['topics'])
    except ValueError as exc:
        raise ValueError(f'parameter topics: {exc}') from exc
    if not topics:
        raise ValueError('parameter topics: nothing to record')
    for topic, msgtype in topics.items():
        try:
            message_class(msgtype)
        except ValueError as exc:
            raise ValueError(f'parameter topics: {topic}: {exc}') from exc
    out = Path(p['output'])
    if unfinished_mcap(out) is not None:
        raise ValueError(f'parameter output: {out} holds an unfinished recording: recover it first '
                         f'(python -m exact.io.recording recover {out}) or move it away')
    return topics


class Recorder(Node):
    """The node; ``writer`` is the open bag, ``counts`` the messages written per topic."""

    def __init__(self, **kwargs) -> None:
        super().__init__('recorder', **kwargs)
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text, read_only=True))
        p = {name: self.get_parameter(name).value for name, *_ in PARAMETERS}
        self.topics = {**check_parameters(p), **(schema.TF_TOPICS if p['record_tf'] else {})}
        self._depth = int(p['qos_depth'])
        self.writer: StreamingBagWriter | None = StreamingBagWriter(p['output'], overwrite=bool(p['overwrite']),
                                                                    fsync=bool(p['fsync']))
        self.counts: Counter[str] = Counter()
        self.subscriptions_by_topic: dict[str, tuple[object, bool]] = {}  # topic -> (subscription, reliable)
        self._wrong_type: set[tuple[str, str]] = set()
        self.create_timer(p['discovery_period_s'], self._discover)
        self.create_timer(p['flush_period_s'], self._flush)
        self.get_logger().info(f"recording {len(self.topics)} topics into {self.writer.path}, flushed every "
                               f"{p['flush_period_s']} s")
        self._discover()

    def _discover(self) -> None:
        for topic, msgtype in self.topics.items():
            infos = self.get_publishers_info_by_topic(topic)
            for i in infos:
                if i.topic_type != msgtype and (topic, i.topic_type) not in self._wrong_type:
                    self._wrong_type.add((topic, i.topic_type))
                    self.get_logger().error(f'{topic}: a publisher offers {i.topic_type}, expected {msgtype}: '
                                            'not recorded')
            infos = [i for i in infos if i.topic_type == msgtype]
            if not infos:
                continue
            qos, reliable = serving_qos(infos, self._depth)
            current = self.subscriptions_by_topic.get(topic)
            if current is not None:
                if not current[1] or reliable:
                    continue
                self.destroy_subscription(current[0])
                self.get_logger().warning(f'{topic}: a best-effort publisher joined: subscription now best effort')
            sub = self.create_subscription(message_class(msgtype), topic, self._writer_of(topic, msgtype), qos,
                                           raw=True)
            self.subscriptions_by_topic[topic] = (sub, reliable)

    def _writer_of(self, topic: str, msgtype: str):
        def write(data: bytes) -> None:
            if self.writer is not None:
                self.writer.write_raw(topic, msgtype, data, self.get_clock().now().nanoseconds)
                self.counts[topic] += 1
        return write

    def _flush(self) -> None:
        if self.writer is not None:
            self.writer.flush()

    def close(self) -> None:
        """Finalise the bag (footer, summary, metadata.yaml); idempotent."""
        if self.writer is None:
            return
        self.writer.close()
        log = self.get_logger() if self.context.ok() else rclpy.logging.get_logger(f'{self.get_name()}.exit')
        log.info(f'{self.writer.path} closed: {sum(self.counts.values())} messages '
                 + ', '.join(f'{t} {n}' for t, n in sorted(self.counts.items())))
        self.writer = None

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args=None) -> int:
    # the bag is finalised on every exit, also after SIGINT/SIGTERM
    return run_node(Recorder, 'recorder', args, (ValueError, BagError, OSError), on_exit=lambda n: n.close())


if __name__ == '__main__':
    raise SystemExit(main())
