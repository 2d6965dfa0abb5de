"""ExACT core library.

ROS-free by design: nothing under ``exact`` imports rclpy or generated message classes, so the valve
models, the simulator, the policy, the workbench and the CAN safety logic run and test without a ROS
graph. ROS nodes live in the ``exact_ros`` package and convert messages at the edge.
"""

from exact.constants import JOINT_NAMES, NEUTRAL, VALVE_MAX, VALVE_MIN

__version__ = '0.1.0'
__all__ = ['JOINT_NAMES', 'NEUTRAL', 'VALVE_MAX', 'VALVE_MIN', '__version__']
