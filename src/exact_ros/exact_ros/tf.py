"""TF at the ROS edge: tf2_msgs/TFMessage <-> (parent, child, 4x4) and the robot state publisher of the nodes.

PyPI has no tf2_ros wheel, so ExACT publishes ``tf2_msgs/msg/TFMessage`` itself, as tf2_ros' broadcasters do:
``/tf`` reliable depth 100, ``/tf_static`` reliable + transient local depth 1 (one message with every static
transform: a late subscriber still receives it), ``/robot_description`` (std_msgs/String, transient local: the URDF,
what robot_state_publisher offers). Lookups go through the core's ``exact.machine.frames.TransformBuffer``.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from exact.machine.frames import FrameTree, TransformBuffer, matrix_from_quaternion, quaternion_from_matrix
from exact.machine.urdf import urdf_xml
from exact_ros.convert import from_time

TF_TOPIC = '/tf'
TF_STATIC_TOPIC = '/tf_static'
ROBOT_DESCRIPTION_TOPIC = '/robot_description'
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def transform_msg(parent: str, child: str, m: np.ndarray, stamp: Time) -> TransformStamped:
    """geometry_msgs/TransformStamped of ``parent_T_child`` (4, 4)."""
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = parent
    msg.child_frame_id = child
    t, q = m[:3, 3], quaternion_from_matrix(m)
    msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z = (float(v) for v in t)
    r = msg.transform.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in q)
    return msg


def tf_message(transforms: list[tuple[str, str, np.ndarray]], stamp: Time) -> TFMessage:
    """TFMessage of (parent, child, parent_T_child) triples, all stamped ``stamp``."""
    return TFMessage(transforms=[transform_msg(p, c, m, stamp) for p, c, m in transforms])


def add_to_buffer(buffer: TransformBuffer, msg: TFMessage, static: bool) -> int:
    """Put every transform of ``msg`` into ``buffer`` (stamped unless ``static``); returns how many were refused
    (a non-finite or zero quaternion, a second parent of a frame), each refusal naming nothing: the caller logs."""
    refused = 0
    for tr in msg.transforms:
        t, r = tr.transform.translation, tr.transform.rotation
        q = np.array([r.x, r.y, r.z, r.w])
        try:
            if not (np.all(np.isfinite(q)) and np.linalg.norm(q) > 1e-9):
                raise ValueError('bad quaternion')
            buffer.set_transform(tr.header.frame_id, tr.child_frame_id, matrix_from_quaternion(q, (t.x, t.y, t.z)),
                                 None if static else from_time(tr.header.stamp))
        except ValueError:
            refused += 1
    return refused


class RobotStatePublisher:
    """What ``robot_state_publisher`` does for ExACT, inside a node: the URDF, static and joint transforms.

    ``tree`` is the machine's :class:`~exact.machine.frames.FrameTree`; the static transforms and the URDF are
    published once at construction (transient local), :meth:`publish_joints` sends the four joint transforms.
    """

    def __init__(self, node: Node, tree: FrameTree) -> None:
        self.tree = tree
        self._tf = node.create_publisher(TFMessage, TF_TOPIC, TF_QOS)
        self._static = node.create_publisher(TFMessage, TF_STATIC_TOPIC, LATCHED_QOS)
        self._description = node.create_publisher(String, ROBOT_DESCRIPTION_TOPIC, LATCHED_QOS)
        self._static.publish(tf_message(tree.static_transforms(), node.get_clock().now().to_msg()))
        self._description.publish(String(data=urdf_xml(tree)))
        self.published = 0

    def publish_joints(self, q, stamp: Time) -> None:
        """/tf of the joints at positions ``q`` (swing, boom, stick, bucket) [rad], stamped ``stamp``."""
        self._tf.publish(tf_message(self.tree.joint_transforms(q), stamp))
        self.published += 1


def camera_info_msg(k: np.ndarray, height: int, width: int, frame_id: str, stamp: Time):
    """sensor_msgs/CameraInfo of a distortion-free pinhole camera with intrinsics ``k`` (3, 3) at height x width."""
    from sensor_msgs.msg import CameraInfo

    k = np.asarray(k, dtype=np.float64)
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(height), int(width)
    msg.distortion_model = 'plumb_bob'
    msg.d = [0.0] * 5
    msg.k = [float(v) for v in k.ravel()]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [float(v) for v in np.hstack([k, np.zeros((3, 1))]).ravel()]
    return msg
