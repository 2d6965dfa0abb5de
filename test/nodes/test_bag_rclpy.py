"""Bags written from rclpy-serialised messages read back with rosbags, and the other way round."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CompressedImage, Image, JointState, PointCloud2, PointField

from exact.data import bagio, schema
from exact_msgs.msg import ActionChunk, BridgeStatus, ValveCommand


def rclpy_samples():
    vc = ValveCommand(swing=0, boom=8190, stick=16380, bucket=65535)
    vc.header.stamp.sec, vc.header.stamp.nanosec, vc.header.frame_id = 10, 5, 'base_link'
    ac = ActionChunk(mode=ActionChunk.MODE_VALVE, chunk_length=2, period=0.125, values=[1.0, 2.0, 3.0, 4.0] * 2,
                     ensembled=[8190.0, 1.0, 2.0, 3.0], inference_time=0.5)
    bs = BridgeStatus(state=BridgeStatus.STATE_ESTOP, detail='e-stop service', last_command_age=-1.0,
                      last_sent=[8190] * 4, frames_sent=12345678901, commands_received=3, commands_clamped=2,
                      commands_rejected=1, watchdog_trips=4, rc_frames_decoded=5)
    js = JointState(name=['swing', 'boom', 'stick', 'bucket'], position=[0.1, 0.2, 0.3, 0.4], velocity=[1.0] * 4)
    ci = CompressedImage(format='jpeg', data=bytes(range(200)))
    im = Image(height=2, width=3, encoding='rgb8', step=9, data=bytes(range(18)))
    pc = PointCloud2(height=1, width=2, point_step=12, row_step=24, is_dense=True,
                     fields=[PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                             for i, n in enumerate('xyz')],
                     data=np.arange(6, dtype=np.float32).tobytes())
    return [
        (schema.VALVE_CMD, 'exact_msgs/msg/ValveCommand', vc),
        ('/exact/action_chunk', 'exact_msgs/msg/ActionChunk', ac),
        ('/exact/bridge_status', 'exact_msgs/msg/BridgeStatus', bs),
        (schema.JOINT_STATES, schema.JOINT_STATE_TYPE, js),
        (schema.CAMERA_FRONT, schema.COMPRESSED_IMAGE_TYPE, ci),
        (schema.ELEVATION_DIG, schema.IMAGE_TYPE, im),
        (schema.LIDAR_POINTS, schema.POINT_CLOUD_TYPE, pc),
    ]


def same(rcl, rb) -> bool:
    """Field-by-field comparison of an rclpy message and a rosbags message (never raw bytes)."""
    for field in rcl.get_fields_and_field_types():
        a, b = getattr(rcl, field), getattr(rb, field)
        if hasattr(a, 'get_fields_and_field_types'):
            if not same(a, b):
                return False
        elif isinstance(a, list) and a and hasattr(a[0], 'get_fields_and_field_types'):
            if len(a) != len(b) or not all(same(x, y) for x, y in zip(a, b)):
                return False
        elif isinstance(a, (bytes, list, np.ndarray)) or hasattr(a, 'tolist'):
            if not np.array_equal(np.frombuffer(bytes(a), np.uint8) if isinstance(a, bytes) else np.asarray(a),
                                  np.asarray(b)):
                return False
        elif a != b:
            return False
    return True


def test_rclpy_to_rosbags(tmp_path):
    with bagio.BagWriter(tmp_path / 'b') as w:
        for topic, msgtype, msg in rclpy_samples():
            w.write_raw(topic, msgtype, serialize_message(msg), log_time_ns=1000)
    read = {m.topic: m.msg for m in bagio.iter_messages(tmp_path / 'b')}
    for topic, _, msg in rclpy_samples():
        assert same(msg, read[topic]), topic


@pytest.mark.parametrize('index', range(7))
def test_rosbags_to_rclpy(tmp_path, index):
    topic, msgtype, rcl = rclpy_samples()[index]
    # build the rosbags twin by deserialising, write it, and deserialise the written bytes with rclpy
    rb = bagio.deserialize(serialize_message(rcl), msgtype)
    with bagio.BagWriter(tmp_path / 'b') as w:
        w.write(topic, rb, log_time_ns=5, msgtype=msgtype)
    from rosbags.rosbag2 import Reader
    with Reader(tmp_path / 'b') as reader:
        raw = [r for _, _, r in reader.messages()]
    back = deserialize_message(raw[0], type(rcl))
    assert same(back, rb)
    assert same(rcl, bagio.deserialize(serialize_message(back), msgtype))
