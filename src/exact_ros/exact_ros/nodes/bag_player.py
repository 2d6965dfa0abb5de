"""bag_player: play a recorded bag's topics with their timing, then exit (a thin wrapper of exact.io.rawbag).

Messages go out as recorded (the stored CDR bytes, header stamps unchanged) on their own topics, spaced as on the
recorded timeline (``timing``: 'log' times or header 'stamp's) divided by ``rate``; ``topics`` selects topics
(empty: all). With ``publish_clock`` the recorded timeline is published on /clock (rosgraph_msgs/Clock): the
time of each message just before it, and ``clock_rate_hz`` updates in between, so nodes with use_sim_time run
on the bag's time. ``loop`` starts over at the end (the clock jumps back) until SIGINT/SIGTERM; otherwise the
process exits with 0 when the last message is out and acknowledged by the reliable subscribers.

Publishers are reliable (depth ``qos_depth``): they serve reliable and best-effort subscribers alike. Messages
published before a subscriber matched are lost to it: ``wait_for_subscribers`` holds playback until every played
topic has that many subscribers (exit code 1 after ``wait_timeout_s``).
"""

from __future__ import annotations

import time
from pathlib import Path

import rclpy
import rclpy.logging
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from exact.data.bagio import BagError
from exact.io.rawbag import TIMINGS, Playback
from exact_ros.convert import message_class, to_time
from exact_ros.node_main import init, shutdown_race, start, try_shutdown

#: (name, default, description with units, dynamic typing: an empty-list default). All read-only.
PARAMETERS: tuple[tuple[str, object, str, bool], ...] = (
    ('bag', '', 'the bag to play (folder with metadata.yaml)', False),
    ('rate', 1.0, 'playback speed factor (2.0: twice as fast) (0, 1000]', False),
    ('topics', [], 'topics to play; [] = all of the bag', True),
    ('timing', 'log', "message spacing from 'log' times or header 'stamp's", False),
    ('loop', False, 'start over at the end, until stopped', False),
    ('publish_clock', False, 'publish the recorded timeline on /clock', False),
    ('clock_rate_hz', 20.0, '/clock updates between messages (0, 1000] [Hz]', False),
    ('wait_for_subscribers', 0, 'subscribers every played topic needs before playback starts', False),
    ('wait_timeout_s', 10.0, 'longest wait for them; then exit with code 1 [s]', False),
    ('qos_depth', 100, 'history depth of the reliable publishers', False),
)


def check_parameters(p: dict) -> Playback:
    """The Playback of parameter values ``p``; ValueError/BagError naming the parameter or the bag."""
    if not p['bag']:
        raise ValueError('parameter bag: give the bag to play (-p bag:=PATH)')
    for name, hi in (('rate', 1000.0), ('clock_rate_hz', 1000.0)):
        if not 0 < p[name] <= hi:
            raise ValueError(f'parameter {name}: {p[name]} must lie in (0, {hi}]')
    if p['timing'] not in TIMINGS:
        raise ValueError(f"parameter timing: {p['timing']!r} is not one of {list(TIMINGS)}")
    if p['wait_for_subscribers'] < 0 or not p['wait_timeout_s'] > 0 or p['qos_depth'] < 1:
        raise ValueError('parameters: need wait_for_subscribers >= 0, wait_timeout_s > 0 [s] and qos_depth >= 1')
    topics = list(p['topics'] or ())  # a params file's `topics: []` arrives untyped (NOT_SET: None)
    if not all(isinstance(t, str) and t for t in topics):
        raise ValueError(f'parameter topics: {topics!r} must be a list of topic names')
    return Playback(Path(p['bag']), topics, p['timing'])


class BagPlayer(Node):
    """The node; :meth:`run` plays the bag (``published`` counts messages sent, ``loops`` finished passes)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('bag_player', **kwargs)
        for name, default, text, dynamic in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text, read_only=True,
                                                                      dynamic_typing=dynamic))
        self.p = {name: self.get_parameter(name).value for name, *_ in PARAMETERS}
        self.playback = check_parameters(self.p)
        qos = QoSProfile(depth=int(self.p['qos_depth']), reliability=ReliabilityPolicy.RELIABLE)
        self.pubs = {t: self.create_publisher(message_class(m), t, qos) for t, m in self.playback.types.items()}
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) if self.p['publish_clock'] else None
        self.published = self.loops = 0

    def run(self, executor) -> int:
        """Wait for subscribers, play (once or looping); 0 when done, 1 if the subscribers never came."""
        p = self.p
        n = p['wait_for_subscribers']
        if n:
            deadline = time.monotonic() + p['wait_timeout_s']
            while (short := [t for t, pub in self.pubs.items() if pub.get_subscription_count() < n]):
                if time.monotonic() > deadline:
                    self.get_logger().error(f'{short}: fewer than {n} subscribers after {p["wait_timeout_s"]} s')
                    return 1
                executor.spin_once(timeout_sec=0.02)
        pb = self.playback
        self.get_logger().info(f'playing {pb.path}: {pb.message_count} messages on {len(self.pubs)} topics at rate '
                               f"{p['rate']} ({pb.timing} timing){', looping' if p['loop'] else ''}")
        while True:
            t0 = time.monotonic()
            self._play_once(executor)
            self.loops += 1
            self.get_logger().info(f'pass {self.loops}: {self.published} messages published, '
                                   f'{time.monotonic() - t0:.2f} s')
            if not p['loop']:
                break
        for pub in self.pubs.values():
            pub.wait_for_all_acked(Duration(seconds=2.0))
        return 0

    def _play_once(self, executor) -> None:
        rate = float(self.p['rate'])
        clock_period = 1.0 / self.p['clock_rate_hz']
        first_ns: int | None = None
        wall0 = next_clock = 0.0
        for t_ns, msg in self.playback:
            if first_ns is None:
                first_ns, wall0 = t_ns, time.monotonic()
                next_clock = wall0
            due = wall0 + (t_ns - first_ns) * 1e-9 / rate
            while (now := time.monotonic()) < due:
                if self.clock_pub is not None and now >= next_clock:
                    self._publish_clock(first_ns * 1e-9 + (now - wall0) * rate)
                    next_clock += clock_period
                wake = min(due, next_clock) if self.clock_pub is not None else due
                executor.spin_once(timeout_sec=max(0.0, min(wake - now, 0.05)))
            if self.clock_pub is not None:
                self._publish_clock(t_ns * 1e-9)
            self.pubs[msg.topic].publish(msg.data)
            self.published += 1

    def _publish_clock(self, t: float) -> None:
        self.clock_pub.publish(Clock(clock=to_time(t)))


def main(args=None) -> int:
    init(args)
    log = rclpy.logging.get_logger('bag_player')
    node, rc = start(BagPlayer, log, (ValueError, BagError))
    if node is None:
        return rc
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    rc = 0
    try:
        rc = node.run(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        log.info(f'stopped: {node.published} messages published')
    except Exception as exc:  # noqa: BLE001 - a signal during spin_once: see node_main.shutdown_race
        if not shutdown_race(exc):
            raise
    finally:
        executor.shutdown()
        node.destroy_node()
        try_shutdown()
    return rc


if __name__ == '__main__':
    raise SystemExit(main())
