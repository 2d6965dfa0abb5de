"""valve_talker: publishes a slow valve-command sweep at a fixed rate (a smoke test of the DDS graph)."""

from __future__ import annotations

import math

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from exact.constants import NEUTRAL
from exact_msgs.msg import ValveCommand
from exact_ros.convert import valve_msg
from exact_ros.node_main import run_node


class ValveTalker(Node):
    def __init__(self, **kwargs):
        super().__init__('valve_talker', **kwargs)
        self.declare_parameter('rate', 10.0, ParameterDescriptor(description='publish rate [Hz]'))
        self.declare_parameter('amplitude', 2000, ParameterDescriptor(description='sweep amplitude [counts]'))
        self.declare_parameter('count', 0, ParameterDescriptor(description='messages to send, 0 = forever'))
        self.declare_parameter('topic', '/excavator/valve_cmd', ParameterDescriptor(read_only=True))
        self._rate = float(self.get_parameter('rate').value)
        self._amp = int(self.get_parameter('amplitude').value)
        self._count = int(self.get_parameter('count').value)
        if not 0 < self._rate <= 1000:
            raise ValueError(f'parameter rate must lie in (0, 1000] Hz, got {self._rate}')
        self._pub = self.create_publisher(ValveCommand, self.get_parameter('topic').value, 10)
        self._sent = 0
        self._timer = self.create_timer(1.0 / self._rate, self._tick)

    def _tick(self) -> None:
        if self._count and self._sent >= self._count:
            self._timer.cancel()
            return
        phase = 2 * math.pi * 0.2 * self._sent / self._rate
        offs = [round(self._amp * math.sin(phase + k * math.pi / 2)) for k in range(4)]
        now = self.get_clock().now().nanoseconds * 1e-9
        self._pub.publish(valve_msg([NEUTRAL + o for o in offs], now))
        self._sent += 1


def main(args=None) -> int:
    return run_node(ValveTalker, 'valve_talker', args)


if __name__ == '__main__':
    main()
