"""camera_preprocessor: camera Image or CompressedImage -> the image the policy reads (wraps exact.io.images).

Each input frame is decoded to RGB, resized to ``height`` x ``width`` with area interpolation (what training does
at load: ``exact.policy.normalize.prepare_image``) and republished as an rgb8 ``sensor_msgs/Image`` with the
input's header (stamp and frame id). Pixels stay uint8 RGB: scaling and the mean/std normalisation happen inside
the policy runner, so a recorder or a viewer of the topic sees a plain image. A frame that cannot be decoded is
counted and logged (throttled), never republished.
"""

from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CompressedImage, Image

from exact.data import schema
from exact.io.images import ImagePreprocess
from exact_ros.convert import image_array, image_msg
from exact_ros.node_main import run_node

INPUT_TYPES = ('auto', 'compressed', 'raw')
QOS_NAMES = ('best_effort', 'reliable')
_D = ImagePreprocess()
#: (name, default, description with units). All read-only: they shape the topics.
PARAMETERS: tuple[tuple[str, object, str], ...] = (
    ('input_topic', schema.CAMERA_FRONT, 'camera input topic'),
    ('input_type', 'auto', "'compressed' (CompressedImage), 'raw' (Image) or 'auto' (compressed if the topic ends "
                           "in /compressed)"),
    ('output_topic', '/camera/front/preprocessed', 'output topic, sensor_msgs/Image rgb8'),
    ('height', _D.height, 'output height (the policy config image_height) [px]'),
    ('width', _D.width, 'output width (the policy config image_width) [px]'),
    ('sensor_qos', 'best_effort', "'best_effort' (qos_profile_sensor_data) or 'reliable' (depth 10), in and out"),
)


def sensor_qos(name: str) -> QoSProfile:
    """The QoS of a sensor stream: ``qos_profile_sensor_data`` or reliable depth 10."""
    if name not in QOS_NAMES:
        raise ValueError(f'parameter sensor_qos: {name!r} is not one of {list(QOS_NAMES)}')
    return qos_profile_sensor_data if name == 'best_effort' else QoSProfile(depth=10,
                                                                             reliability=ReliabilityPolicy.RELIABLE)


def check_parameters(p: dict) -> tuple[ImagePreprocess, type]:
    """(preprocessing, input message class) of parameter values ``p``; ValueError naming the parameter."""
    if p['input_type'] not in INPUT_TYPES:
        raise ValueError(f"parameter input_type: {p['input_type']!r} is not one of {list(INPUT_TYPES)}")
    sensor_qos(p['sensor_qos'])
    if p['input_topic'] == p['output_topic']:
        raise ValueError(f"parameters input_topic and output_topic are both {p['input_topic']!r}")
    compressed = p['input_type'] == 'compressed' or (p['input_type'] == 'auto'
                                                     and p['input_topic'].rstrip('/').endswith('/compressed'))
    try:
        pre = ImagePreprocess(height=p['height'], width=p['width'])
    except ValueError as exc:
        raise ValueError(f'parameter {exc}') from exc
    return pre, CompressedImage if compressed else Image


class CameraPreprocessor(Node):
    """Subscribes ``input_topic``, publishes ``output_topic``; ``frames_in``/``frames_out``/``rejected`` count."""

    def __init__(self, **kwargs) -> None:
        super().__init__('camera_preprocessor', **kwargs)
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text, read_only=True))
        p = {name: self.get_parameter(name).value for name, *_ in PARAMETERS}
        self.preprocess, msg_type = check_parameters(p)
        qos = sensor_qos(p['sensor_qos'])
        self.frames_in = self.frames_out = self.rejected = 0
        self._pub = self.create_publisher(Image, p['output_topic'], qos)
        self._sub = self.create_subscription(msg_type, p['input_topic'], self._on_image, qos)
        self.get_logger().info(f"{p['input_topic']} ({msg_type.__name__}) -> {p['output_topic']} "
                               f'{self.preprocess.height}x{self.preprocess.width} rgb8')

    def _on_image(self, msg: CompressedImage | Image) -> None:
        self.frames_in += 1
        try:
            rgb = self.preprocess(image_array(msg), 'camera frame')
        except ValueError as exc:
            self.rejected += 1
            self.get_logger().warning(f'frame {self.frames_in} refused ({self.rejected} so far): {exc}',
                                      throttle_duration_sec=1.0)
            return
        out = image_msg(rgb, 0.0, msg.header.frame_id)
        out.header.stamp = msg.header.stamp
        self._pub.publish(out)
        self.frames_out += 1


def main(args=None) -> int:
    return run_node(CameraPreprocessor, 'camera_preprocessor', args)


if __name__ == '__main__':
    raise SystemExit(main())
