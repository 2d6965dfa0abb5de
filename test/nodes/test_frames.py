"""TF, URDF, CameraInfo and /diagnostics on real DDS (localhost): state_publisher, sim_excavator, the cropper reading
TF, camera_preprocessor, and a recorded bag whose LiDAR cloud resolves to base_link in an independent reader."""

from __future__ import annotations

import re
import uuid

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, JointState, PointCloud2
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from exact.constants import NEUTRAL
from exact.data import schema
from exact.io.images import camera_intrinsics, resized_intrinsics
from exact.machine import load_excavator, mount_transform
from exact.machine.frames import TransformBuffer, frame_tree, matrix_from_quaternion
from exact.machine.urdf import urdf_xml
from exact.world.elevation import transform_points
from exact_msgs.msg import ValveCommand
from exact_ros.convert import compressed_image_msg, from_time, joint_state_msg, point_cloud_msg, to_time, valve_msg
from exact_ros.nodes.camera_preprocessor import CameraPreprocessor
from exact_ros.nodes.elevation_map_cropper import ElevationMapCropper
from exact_ros.nodes.recorder import Recorder
from exact_ros.nodes.sim_excavator import SimExcavator
from exact_ros.nodes.state_publisher import StatePublisher
from exact_ros.tf import LATCHED_QOS, tf_message
from rosutil import RosContext

TIMEOUT = 20.0
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
P = load_excavator()
FRAME_TOPICS = [schema.TF, schema.TF_STATIC, '/robot_description', '/diagnostics', schema.CAMERA_INFO]


def cli(ns: str, topics) -> list[str]:
    return ['--ros-args', *[a for t in topics for a in ('-r', f'{t}:={ns}{t}')]]


def add(ros: RosContext, node):
    ros.executor.add_node(node)
    ros.nodes.append(node)
    return node


def matrices(msg: TFMessage) -> dict[tuple[str, str], np.ndarray]:
    out = {}
    for tr in msg.transforms:
        t, r = tr.transform.translation, tr.transform.rotation
        out[(tr.header.frame_id, tr.child_frame_id)] = matrix_from_quaternion((r.x, r.y, r.z, r.w), (t.x, t.y, t.z))
    return out


def test_state_publisher_sends_the_urdf_the_static_tree_latched_and_the_joints_at_their_stamp():
    ns = f'/sp{uuid.uuid4().hex[:10]}'
    tree = frame_tree(P)
    with RosContext() as ros:
        node = add(ros, StatePublisher(context=ros.context, cli_args=cli(ns, [schema.JOINT_STATES, *FRAME_TOPICS])))
        test = ros.node('sp_test')
        # subscribed after the node published them: transient local still delivers both
        static, desc, dyn = [], [], []
        test.create_subscription(TFMessage, f'{ns}{schema.TF_STATIC}', static.append, LATCHED_QOS)
        test.create_subscription(String, f'{ns}/robot_description', desc.append, LATCHED_QOS)
        test.create_subscription(TFMessage, f'{ns}{schema.TF}', dyn.append, RELIABLE)
        pub = test.create_publisher(JointState, f'{ns}{schema.JOINT_STATES}', RELIABLE)
        ros.spin_until(lambda: static and desc, TIMEOUT, 'the latched /tf_static and /robot_description')
        assert desc[0].data == urdf_xml(P)
        got = matrices(static[0])
        assert set(got) == {(p, c) for p, c, _ in tree.static_transforms()}
        for p, c, m in tree.static_transforms():
            np.testing.assert_allclose(got[(p, c)], m, atol=1e-12)
        ros.spin_until(lambda: pub.get_subscription_count() and node.publisher._tf.get_subscription_count(),
                       TIMEOUT, 'joint states and /tf to match')
        q = [0.3, 0.2, 1.4, 0.9]
        pub.publish(joint_state_msg(q, 1234.5))
        pub.publish(joint_state_msg([0.1, float('nan'), 1.0, 1.0], 1234.6))  # refused, never published
        ros.spin_until(lambda: dyn and node.rejected == 1, TIMEOUT, '/tf of the joint state and the refusal')
        assert len(dyn) == 1 and all(tr.header.stamp == to_time(1234.5) for tr in dyn[0].transforms)
        got = matrices(dyn[0])
        for p, c, m in tree.joint_transforms(q):
            np.testing.assert_allclose(got[(p, c)], m, atol=1e-9)


def sim_rig(ros: RosContext, ns: str, **params):
    params = {'valve_model': 'paper_linear', 'sensors': 'render', 'resolution': [48, 64], 'lidar_beams': [8, 64],
              'lidar_every': 2, **params}
    return add(ros, SimExcavator(context=ros.context, cli_args=cli(ns, [*schema.TOPICS, *FRAME_TOPICS]),
                                 parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]))


def test_sim_excavator_publishes_tf_of_its_joint_states_camera_info_and_diagnostics():
    ns = f'/st{uuid.uuid4().hex[:10]}'
    with RosContext() as ros:
        sim = sim_rig(ros, ns)
        sim.diagnostics.timer.timer_period_ns = int(0.2e9)  # faster reports in the test
        sim.diagnostics.timer.reset()
        test = ros.node('st_test')
        joints, tf, info, cams, diags = [], [], [], [], []
        test.create_subscription(JointState, f'{ns}{schema.JOINT_STATES}', joints.append, RELIABLE)
        test.create_subscription(TFMessage, f'{ns}{schema.TF}', tf.append, RELIABLE)
        test.create_subscription(CameraInfo, f'{ns}{schema.CAMERA_INFO}', info.append, BEST_EFFORT)
        test.create_subscription(CompressedImage, f'{ns}{schema.CAMERA_FRONT}', cams.append, BEST_EFFORT)
        test.create_subscription(DiagnosticArray, f'{ns}/diagnostics', diags.append, RELIABLE)
        ros.spin_until(lambda: len(joints) >= 3 and len(tf) >= 3 and info and cams and diags, TIMEOUT,
                       'joint states, /tf, camera info and diagnostics')
        pub = test.create_publisher(ValveCommand, f'{ns}{schema.VALVE_CMD}', RELIABLE)
        ros.spin_until(lambda: pub.get_subscription_count(), TIMEOUT, 'the valve subscription')
        pub.publish(valve_msg([NEUTRAL, NEUTRAL, NEUTRAL, 99999 % 65536], 1.0))  # 34463 > 16380: refused
        ros.spin_until(lambda: any(d.status[0].level == DiagnosticStatus.WARN and 'rejected' in d.status[0].message
                                   for d in diags), TIMEOUT, 'a WARN report naming the refused command')
    by_stamp = {(m.transforms[0].header.stamp.sec, m.transforms[0].header.stamp.nanosec): m for m in tf}
    tree = frame_tree(P)
    for js in joints[:3]:
        m = by_stamp[(js.header.stamp.sec, js.header.stamp.nanosec)]  # /tf carries every joint state's stamp
        got = matrices(m)
        for p, c, expected in tree.joint_transforms(js.position):
            np.testing.assert_allclose(got[(p, c)], expected, atol=1e-9)
    ci = info[0]
    assert (ci.height, ci.width) == (48, 64) and ci.header.frame_id == 'camera_front_optical'
    np.testing.assert_allclose(np.reshape(ci.k, (3, 3)), camera_intrinsics(48, 64))
    assert any(ci.header.stamp == c.header.stamp for c in cams)  # beside its image
    first = diags[0].status[0]
    assert first.name.endswith('sim_excavator: simulated machine')
    # healthy: OK; on a loaded host a step may also overrun its 0.1 s period, and that is reported (WARN) too
    assert first.level == DiagnosticStatus.OK or (
        first.level == DiagnosticStatus.WARN and re.fullmatch(r'in the last period: \d+ overruns', first.message)), \
        first.message
    warn = next(d.status[0] for d in diags if d.status[0].level == DiagnosticStatus.WARN
                and 'rejected' in d.status[0].message)
    values = {kv.key: kv.value for kv in warn.values}
    assert 'rejected' in warn.message and values['refused_commands'] == '1' and int(values['steps']) >= 1


def test_cropper_takes_the_lidar_pose_from_tf_and_falls_back_to_the_machine_file():
    ns = f'/ct{uuid.uuid4().hex[:10]}'
    tree = frame_tree(P)
    topics = [schema.LIDAR_POINTS, schema.JOINT_STATES, schema.ELEVATION_DIG, schema.ELEVATION_DUMP, *FRAME_TOPICS]
    with RosContext() as ros:
        node = add(ros, ElevationMapCropper(context=ros.context, cli_args=cli(ns, topics), parameter_overrides=[
            Parameter('sensor_qos', value='reliable'), Parameter('image_height', value=48),
            Parameter('image_width', value=64)]))
        test = ros.node('ct_test')
        out = []
        test.create_subscription(Image, f'{ns}{schema.ELEVATION_DIG}', out.append, RELIABLE)
        clouds = test.create_publisher(PointCloud2, f'{ns}{schema.LIDAR_POINTS}', RELIABLE)
        joints = test.create_publisher(JointState, f'{ns}{schema.JOINT_STATES}', RELIABLE)
        tf = test.create_publisher(TFMessage, f'{ns}{schema.TF}', RELIABLE)
        static = test.create_publisher(TFMessage, f'{ns}{schema.TF_STATIC}', LATCHED_QOS)
        ros.spin_until(lambda: all(p.get_subscription_count() for p in (clouds, joints, tf, static)), TIMEOUT,
                       'the cropper to match')
        points = np.zeros((10, 3), np.float32)
        # no transforms yet: the machine file's mount and the swing of the joint states
        joints.publish(joint_state_msg([0.2, 0.5, 1.5, 1.5], 10.0))
        clouds.publish(point_cloud_msg(points, 10.0, 'lidar'))
        ros.spin_until(lambda: node.cropper.poses['machine_file'] == 1, TIMEOUT, 'a crop posed by the machine file')
        # the tree on TF, with a mount 2 m higher than the file's: the cropper must use TF's
        moved = [(p, c, m.copy()) for p, c, m in tree.static_transforms()]
        for _, c, m in moved:
            if c == 'lidar':
                m[2, 3] += 2.0
        static.publish(tf_message(moved, to_time(0.0)))
        clouds.publish(point_cloud_msg(points, 11.0, 'lidar'))  # newer than any /tf: waits for it
        ros.spin_until(lambda: node.cropper.pending == 1, TIMEOUT, 'the cloud to wait')
        ros.spin_until(lambda: node.cropper.tf.frames >= {'map', 'lidar'}, TIMEOUT, '/tf_static in the buffer')
        assert node.cropper.pending == 1  # the static part alone does not join lidar to map: still waiting
        tf.publish(tf_message(tree.joint_transforms([0.2, 0.5, 1.5, 1.5]), to_time(11.0)))
        ros.spin_until(lambda: node.cropper.poses['tf'] == 1 and len(out) == 2, TIMEOUT, 'a crop posed by TF')
        world_T_lidar = node.cropper.tf.lookup('map', 'lidar', 11.0)
    expected = mount_transform(P.lidar_mount, 0.2)
    expected[2, 3] += 2.0
    np.testing.assert_allclose(world_T_lidar, expected, atol=1e-9)
    assert node.cropper.pending == 0 and len(out) == 2 and node.cropper.dropped == {}


def test_preprocessor_publishes_the_scaled_camera_info_beside_each_image():
    tag = f'/pc{uuid.uuid4().hex[:10]}'
    with RosContext() as ros:
        node = add(ros, CameraPreprocessor(context=ros.context, parameter_overrides=[
            Parameter('input_topic', value=f'{tag}/in/compressed'), Parameter('output_topic', value=f'{tag}/out'),
            Parameter('input_info_topic', value=f'{tag}/in_info'), Parameter('output_info_topic', value=f'{tag}/info'),
            Parameter('height', value=24), Parameter('width', value=32), Parameter('sensor_qos', value='reliable')]))
        test = ros.node('pc_test')
        infos = []
        test.create_subscription(CameraInfo, f'{tag}/info', infos.append, RELIABLE)
        img_pub = test.create_publisher(CompressedImage, f'{tag}/in/compressed', RELIABLE)
        ros.spin_until(lambda: img_pub.get_subscription_count() and node._info_pub.get_subscription_count(),
                       TIMEOUT, 'the preprocessor to match')
        image = np.full((48, 64, 3), 100, np.uint8)
        img_pub.publish(compressed_image_msg(image, 5.0, 'png'))
        ros.spin_until(lambda: infos, TIMEOUT, 'the camera info')
        k_in = np.array([[50.0, 0.0, 30.0], [0.0, 50.0, 20.0], [0.0, 0.0, 1.0]])
        info_pub = test.create_publisher(CameraInfo, f'{tag}/in_info', RELIABLE)
        ros.spin_until(lambda: info_pub.get_subscription_count(), TIMEOUT, 'the input info subscription')
        msg = CameraInfo(height=48, width=64, k=list(k_in.ravel()))
        info_pub.publish(msg)
        ros.spin_until(lambda: node._input_info is not None, TIMEOUT, 'the input camera info')
        img_pub.publish(compressed_image_msg(image, 6.0, 'png'))
        ros.spin_until(lambda: len(infos) == 2, TIMEOUT, 'the second camera info')
        report = node.diagnostics._report()
    first, second = infos
    assert (first.height, first.width, first.header.frame_id) == (24, 32, 'camera_front_optical')
    assert first.header.stamp == to_time(5.0) and second.header.stamp == to_time(6.0)
    np.testing.assert_allclose(np.reshape(first.k, (3, 3)), resized_intrinsics(camera_intrinsics(48, 64),
                                                                               (48, 64), (24, 32)))
    k2 = np.reshape(second.k, (3, 3))
    np.testing.assert_allclose(k2, [[25.0, 0.0, 14.75], [0.0, 25.0, 9.75], [0.0, 0.0, 1.0]])  # (30 + .5) / 2 - .5
    assert report[0] == DiagnosticStatus.OK and report[2]['frames_out'] == 2 and report[2]['camera_info'] == 'input'


def test_a_recorded_bag_carries_tf_static_and_its_lidar_cloud_resolves_to_base_link(tmp_path):
    """The must-show: a recorder bag read by rosbags' AnyReader (not ExACT's bag module)."""
    from rosbags.highlevel import AnyReader

    from exact.data.msgdefs import typestore

    ns = f'/rb{uuid.uuid4().hex[:10]}'
    out_bag = tmp_path / 'episode_000'
    with RosContext() as ros:
        sim_rig(ros, ns, publish_elevation=False)
        rec = add(ros, Recorder(context=ros.context, cli_args=cli(ns, [*schema.TOPICS, *FRAME_TOPICS]),
                                parameter_overrides=[Parameter('output', value=str(out_bag))]))
        test = ros.node('rb_test')
        pub = test.create_publisher(ValveCommand, f'{ns}{schema.VALVE_CMD}', 10)
        clock = test.get_clock()
        test.create_timer(0.1, lambda: pub.publish(valve_msg([NEUTRAL + 3000, NEUTRAL, NEUTRAL, NEUTRAL],
                                                             clock.now().nanoseconds * 1e-9)))  # swing turns
        ros.spin_until(lambda: rec.counts[schema.LIDAR_POINTS] >= 3 and rec.counts[schema.TF_STATIC] == 1
                       and rec.counts[schema.TF] >= 6, 40, '3 clouds, /tf_static and /tf in the bag')
        rec.close()
    with AnyReader([out_bag], default_typestore=typestore()) as reader:
        assert {schema.TF_STATIC, schema.TF, schema.LIDAR_POINTS} <= set(reader.topics)
        buf, clouds, swings = TransformBuffer(), [], {}
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic in (schema.TF, schema.TF_STATIC):
                for tr in msg.transforms:
                    t, r = tr.transform.translation, tr.transform.rotation
                    stamp = tr.header.stamp.sec + tr.header.stamp.nanosec * 1e-9
                    buf.set_transform(tr.header.frame_id, tr.child_frame_id,
                                      matrix_from_quaternion((r.x, r.y, r.z, r.w), (t.x, t.y, t.z)),
                                      None if conn.topic == schema.TF_STATIC else stamp)
            elif conn.topic == schema.LIDAR_POINTS:
                clouds.append(msg)
            elif conn.topic == schema.JOINT_STATES:
                swings[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = msg.position[0]
    checked = 0
    for cloud in clouds:
        key = (cloud.header.stamp.sec, cloud.header.stamp.nanosec)
        if key not in swings:
            continue  # the bag's first/last cloud may lack its joint state
        assert cloud.header.frame_id == 'lidar'
        base_T_lidar = buf.lookup('base_link', cloud.header.frame_id, from_time(cloud.header.stamp))
        np.testing.assert_allclose(base_T_lidar, mount_transform(P.lidar_mount, swings[key]), atol=1e-6)
        pts = np.frombuffer(bytes(cloud.data), '<f4').reshape(-1, 3)
        assert np.isfinite(transform_points(base_T_lidar, pts)).all() and len(pts) > 0
        checked += 1
    assert checked >= 2
    assert len(set(swings.values())) > 2  # the swing moved: a fixed pose would not tell the frames apart


@pytest.mark.parametrize('bad', ['nan', 'zero'])
def test_the_cropper_counts_transforms_it_cannot_use(bad):
    from exact_ros.tf import add_to_buffer

    msg = tf_message([('map', 'base_link', np.eye(4))], to_time(1.0))
    r = msg.transforms[0].transform.rotation
    r.x, r.y, r.z, r.w = (float('nan'), 0.0, 0.0, 1.0) if bad == 'nan' else (0.0, 0.0, 0.0, 0.0)
    buf = TransformBuffer()
    assert add_to_buffer(buf, msg, static=True) == 1 and buf.frames == set()
