"""camera_preprocessor: camera Image or CompressedImage -> the image the policy reads (wraps exact.io.images).

Each input frame is decoded to RGB, resized to ``height`` x ``width`` with area interpolation (what training does
at load: ``exact.policy.normalize.prepare_image``) and republished as an rgb8 ``sensor_msgs/Image`` with the
input's header (stamp and frame id). Pixels stay uint8 RGB: scaling and the mean/std normalisation happen inside
the policy runner, so a recorder or a viewer of the topic sees a plain image. A frame that cannot be decoded is
counted and logged (throttled), never republished.

Beside each output image, ``output_info_topic`` carries its ``sensor_msgs/CameraInfo``: the input camera's
intrinsics (the last message on ``input_info_topic`` of the frame's size; without one, the simulated camera of
params/machine/sensors.yaml at the frame's size) scaled to the output size, frame ``camera_front_optical``.
``/diagnostics`` every second: frames in, out and refused.
"""

from __future__ import annotations

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from exact.data import schema
from exact.io.images import ImagePreprocess, camera_intrinsics, resized_intrinsics
from exact.machine.frames import FRAME_CAMERA_OPTICAL
from exact_ros.convert import image_array, image_msg
from exact_ros.diagnostics import OK, WARN, Counts, Diagnostics
from exact_ros.node_main import run_node
from exact_ros.tf import camera_info_msg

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
    ('input_info_topic', schema.CAMERA_INFO, "the input camera's CameraInfo ('' = the sensors.yaml camera model)"),
    ('output_info_topic', '/camera/front/preprocessed/camera_info', 'CameraInfo of the output images'),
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
        self._info_pub = self.create_publisher(CameraInfo, p['output_info_topic'], qos)
        self._input_info: CameraInfo | None = None
        self._k_cache: dict[tuple, object] = {}
        if p['input_info_topic']:
            self.create_subscription(CameraInfo, p['input_info_topic'], self._on_info, qos)
        self._counts = Counts()
        self.diagnostics = Diagnostics(self, 'camera preprocessing', 'camera', self._report)
        self.get_logger().info(f"{p['input_topic']} ({msg_type.__name__}) -> {p['output_topic']} "
                               f'{self.preprocess.height}x{self.preprocess.width} rgb8')

    def _on_image(self, msg: CompressedImage | Image) -> None:
        self.frames_in += 1
        try:
            frame = image_array(msg)
            rgb = self.preprocess(frame, 'camera frame')
        except ValueError as exc:
            self.rejected += 1
            self.get_logger().warning(f'frame {self.frames_in} refused ({self.rejected} so far): {exc}',
                                      throttle_duration_sec=1.0)
            return
        out = image_msg(rgb, 0.0, msg.header.frame_id)
        out.header.stamp = msg.header.stamp
        self._pub.publish(out)
        k = self._output_k(rgb.shape[:2], frame.shape[:2])
        self._info_pub.publish(camera_info_msg(k, *rgb.shape[:2], FRAME_CAMERA_OPTICAL, msg.header.stamp))
        self.frames_out += 1

    def _on_info(self, msg: CameraInfo) -> None:
        self._input_info = msg

    def _output_k(self, out_hw: tuple[int, int], in_hw: tuple[int, int]):
        """K of the output: the input CameraInfo's (if it has the frame's size) or the sensors.yaml camera's."""
        info = self._input_info
        if info is not None and (info.height, info.width) == in_hw:
            return resized_intrinsics(np.reshape(info.k, (3, 3)), in_hw, out_hw)
        if in_hw not in self._k_cache:
            self._k_cache[in_hw] = camera_intrinsics(*in_hw)
        return resized_intrinsics(self._k_cache[in_hw], in_hw, out_hw)

    def _report(self) -> tuple[bytes, str, dict]:
        new = {k: self._counts.delta(k, v) for k, v in (('in', self.frames_in), ('out', self.frames_out),
                                                         ('refused', self.rejected))}
        values = {'frames_in': self.frames_in, 'frames_out': self.frames_out, 'frames_refused': self.rejected,
                  'output_size': f'{self.preprocess.height}x{self.preprocess.width}',
                  'camera_info': 'input' if self._input_info is not None else 'sensors.yaml'}
        if new['refused']:
            return WARN, f"{new['refused']} of {new['in']} frames refused in the last period", values
        return OK, f"{new['out']} frames in the last period", values


def main(args=None) -> int:
    return run_node(CameraPreprocessor, 'camera_preprocessor', args)


if __name__ == '__main__':
    raise SystemExit(main())
