"""state_publisher: the machine's URDF and TF from its joint states (robot_state_publisher for ExACT).

On the machine (and in any graph without sim_excavator, which publishes the same itself): ``/robot_description``
(std_msgs/String, transient local) with the URDF generated from ``machine_file`` (``exact.machine.urdf``),
``/tf_static`` (transient local) with the fixed transforms (map -> base_link, the bucket tip, the camera body and
optical frames, the LiDAR mount) and, for every ``/excavator/joint_states`` message, ``/tf`` with the four joint
transforms (swing, boom, stick, bucket) stamped with the joint state's stamp. A joint state without the four
named positions, or with a non-finite one, is refused (counted, logged), never published.
"""

from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from exact.data import schema
from exact.machine.frames import frame_tree
from exact.machine.params import load_excavator
from exact_ros.convert import joint_positions
from exact_ros.node_main import run_node
from exact_ros.tf import RobotStatePublisher

#: (name, default, description). All read-only.
PARAMETERS: tuple[tuple[str, object, str], ...] = (
    ('machine_file', '', "excavator parameters (links, limits, mounts); '' = params/machine/excavator_21t.yaml"),
)


class StatePublisher(Node):
    """The node; ``publisher`` is the :class:`RobotStatePublisher`, ``rejected`` counts refused joint states."""

    def __init__(self, **kwargs) -> None:
        super().__init__('state_publisher', **kwargs)
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text, read_only=True))
        machine = load_excavator(self.get_parameter('machine_file').value or None)
        self.publisher = RobotStatePublisher(self, frame_tree(machine))
        self.rejected = 0
        # joint states are reliable (sim_excavator, the bridge side); a reliable subscription would not hear a
        # best-effort publisher: best effort hears both
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(JointState, schema.JOINT_STATES, self._on_joints, qos)
        self.get_logger().info(f'{machine.name}: /robot_description, /tf_static; /tf from {schema.JOINT_STATES}')

    def _on_joints(self, msg: JointState) -> None:
        try:
            self.publisher.publish_joints(joint_positions(msg), msg.header.stamp)
        except ValueError as exc:
            self.rejected += 1
            self.get_logger().warning(f'joint state refused ({self.rejected} so far): {exc}',
                                      throttle_duration_sec=1.0)


def main(args=None) -> int:
    return run_node(StatePublisher, 'state_publisher', args, (ValueError, OSError))


if __name__ == '__main__':
    raise SystemExit(main())
