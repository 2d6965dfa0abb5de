"""valve_listener: receives ValveCommand messages, prints each and a summary, exits after ``count``."""

from __future__ import annotations

import rclpy
import rclpy.logging
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from exact_msgs.msg import ValveCommand
from exact_ros.convert import from_time, valve_values
from exact_ros.node_main import init, start, try_shutdown


class ValveListener(Node):
    def __init__(self, **kwargs):
        super().__init__('valve_listener', **kwargs)
        self.declare_parameter('count', 20, ParameterDescriptor(description='messages to receive, 0 = forever'))
        self.declare_parameter('topic', '/excavator/valve_cmd', ParameterDescriptor(read_only=True))
        self._count = int(self.get_parameter('count').value)
        self.received: list[tuple[float, list[int]]] = []
        self.create_subscription(ValveCommand, self.get_parameter('topic').value, self._on_cmd, 10)

    def _on_cmd(self, msg: ValveCommand) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        stamp = from_time(msg.header.stamp)
        vals = [int(v) for v in valve_values(msg)]
        self.received.append((now - stamp, vals))
        print(f'valve_cmd #{len(self.received)}: swing {vals[0]} boom {vals[1]} stick {vals[2]} bucket {vals[3]} '
              f'(latency {1e3 * (now - stamp):.2f} ms)', flush=True)

    @property
    def done(self) -> bool:
        return bool(self._count) and len(self.received) >= self._count


def main(args=None) -> None:
    init(args)
    node, _ = start(ValveListener, rclpy.logging.get_logger('valve_listener'), ())
    if node is None:
        return
    try:
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.5)
        if node.received:
            lat = sorted(r[0] for r in node.received)
            print(f'received {len(lat)} ValveCommand messages over DDS; latency p50 {1e3 * lat[len(lat) // 2]:.2f} ms, '
                  f'max {1e3 * lat[-1]:.2f} ms', flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        try_shutdown()


if __name__ == '__main__':
    main()
