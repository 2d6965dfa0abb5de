"""elevation_map_cropper and camera_preprocessor on real DDS (localhost), in-process with private contexts.

Synthetic inputs with known content: flat point patches of known heights in the dig and dump zones (in the world
frame, and in the LiDAR frame at a known swing), and images whose resized form is computed independently.
"""

from __future__ import annotations

import uuid

import cv2
import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CompressedImage, Image, JointState, PointCloud2

from exact.constants import NEUTRAL
from exact.data import schema
from exact.io.cropper import CropperConfig, ElevationCropper
from exact.io.images import preprocess_image
from exact.machine.kinematics import mount_transform
from exact.machine.params import load_excavator
from exact.world.elevation import ElevationMapConfig, ElevationMapper, transform_points
from exact.world.worksite import load_sensors_config, load_worksite_config
from exact_msgs.msg import ValveCommand
from exact_ros.convert import (
    compressed_image_msg,
    image_array,
    image_msg,
    joint_state_msg,
    point_cloud_msg,
    to_time,
    valve_msg,
)
from exact_ros.nodes import camera_preprocessor as cp
from exact_ros.nodes import elevation_map_cropper as emc
from exact_ros.nodes.sim_excavator import SimExcavator
from rosutil import ROOT, RosContext

TIMEOUT = 10.0
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
TERRAIN = load_worksite_config().terrain
HEIGHTS = {'dig': 0.5, 'dump': 1.0}  # [m]


def zone_patch(zone, z: float, step: float = 0.05) -> np.ndarray:
    """Points (N, 3) covering ``zone`` on a grid at height ``z`` [m] (world frame)."""
    u = np.arange(-0.5 * zone.length + step / 2, 0.5 * zone.length, step)
    v = np.arange(-0.5 * zone.width + step / 2, 0.5 * zone.width, step)
    uu, vv = np.meshgrid(u, v, indexing='ij')
    x, y = zone.to_world(uu.ravel(), vv.ravel())
    return np.stack([x, y, np.full(x.shape, z)], axis=1).astype(np.float32)


def world_cloud() -> np.ndarray:
    rng = np.random.default_rng(0)
    clutter = rng.uniform([-10, -10, -0.2], [10, 10, 0.2], size=(2000, 3)).astype(np.float32)  # outside: ignored
    return np.concatenate([zone_patch(TERRAIN.dig_zone, HEIGHTS['dig']), zone_patch(TERRAIN.dump_zone, HEIGHTS['dump']),
                           clutter])


def expected_color(z: float, config: ElevationMapConfig) -> np.ndarray:
    """RGB of height ``z`` [m] through the configured colour map."""
    g = np.uint8(round(255 * (z - config.z_min) / (config.z_max - config.z_min)))
    bgr = cv2.applyColorMap(np.full((1, 1), g, np.uint8), getattr(cv2, f'COLORMAP_{config.colormap.upper()}'))
    return bgr[0, 0, ::-1]


class Rig:
    def __init__(self, node_cls, topics: list[str], **params) -> None:
        self.ns = f'/sn{uuid.uuid4().hex[:10]}'
        remaps = [a for t in topics for a in ('-r', f'{t}:={self.ns}{t}')]
        self.ros = RosContext()
        self.node = node_cls(context=self.ros.context, cli_args=['--ros-args', *remaps],
                             parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        self.ros.executor.add_node(self.node)
        self.ros.nodes.append(self.node)
        self.test = self.ros.node('sensor_test')

    def t(self, name: str) -> str:
        return f'{self.ns}{name}'

    def wait(self, predicate, what: str) -> None:
        self.ros.spin_until(predicate, TIMEOUT, what)


@pytest.fixture()
def rigs():
    made: list[Rig] = []

    def make(*args, **kwargs) -> Rig:
        made.append(Rig(*args, **kwargs))
        return made[-1]

    yield make
    for r in made:
        r.ros.close()


def cropper_rig(rigs, **params) -> tuple[Rig, dict[str, list[Image]], object, object]:
    r = rigs(emc.ElevationMapCropper, [schema.LIDAR_POINTS, schema.JOINT_STATES, schema.ELEVATION_DIG,
                                       schema.ELEVATION_DUMP], sensor_qos='reliable', **params)
    out: dict[str, list[Image]] = {'dig': [], 'dump': []}
    for zone, topic in (('dig', schema.ELEVATION_DIG), ('dump', schema.ELEVATION_DUMP)):
        r.test.create_subscription(Image, r.t(topic), out[zone].append, RELIABLE)
    cloud_pub = r.test.create_publisher(PointCloud2, r.t(schema.LIDAR_POINTS), RELIABLE)
    joint_pub = r.test.create_publisher(JointState, r.t(schema.JOINT_STATES), RELIABLE)
    r.wait(lambda: cloud_pub.get_subscription_count() and joint_pub.get_subscription_count()
           and all(p.get_subscription_count() for p in r.node._pubs.values()), 'the cropper to match')
    return r, out, cloud_pub, joint_pub


def test_cropper_turns_a_world_frame_cloud_into_two_images_of_the_configured_size(rigs):
    r, out, cloud_pub, _ = cropper_rig(rigs, image_height=120, image_width=160)
    points = world_cloud()
    cloud_pub.publish(point_cloud_msg(points, 1234.5, schema.FRAME_MAP))
    r.wait(lambda: out['dig'] and out['dump'], 'both elevation images')
    config = r.node.cropper.config.elevation
    reference = ElevationMapper({'dig': TERRAIN.dig_zone, 'dump': TERRAIN.dump_zone}, config).images(points)
    for zone in ('dig', 'dump'):
        msg = out[zone][0]
        img = image_array(msg)
        assert img.shape == (120, 160, 3) and msg.encoding == 'rgb8' and msg.header.frame_id == schema.FRAME_MAP
        assert msg.header.stamp == to_time(1234.5)
        np.testing.assert_array_equal(img, reference[zone])
        np.testing.assert_array_equal(img[60, 80], expected_color(HEIGHTS[zone], config))  # the patch height
        assert np.all(img == img[60, 80])  # flat patch over the whole zone: one colour


def test_cropper_moves_a_lidar_frame_cloud_with_the_swing(rigs):
    r, out, cloud_pub, joint_pub = cropper_rig(rigs)
    swing = 0.35
    lidar_T_world = np.linalg.inv(mount_transform(load_excavator().lidar_mount, swing))
    points = transform_points(lidar_T_world, world_cloud())
    stamp = 2000.0
    cloud_pub.publish(point_cloud_msg(points, stamp, schema.FRAME_LIDAR))  # before its joint state: it waits
    r.wait(lambda: r.node.cropper.pending == 1, 'the cloud to wait for a joint state')
    assert not out['dig']
    joint_pub.publish(joint_state_msg([swing - 0.1, 0.5, 1.5, 1.5], stamp - 0.1))
    joint_pub.publish(joint_state_msg([swing + 0.1, 0.5, 1.5, 1.5], stamp + 0.1))  # interpolated: swing at stamp
    r.wait(lambda: out['dig'] and out['dump'], 'both elevation images')
    config = r.node.cropper.config.elevation
    for zone in ('dig', 'dump'):
        img = image_array(out[zone][0])
        assert img.shape == (480, 640, 3)  # the schema's size by default
        centre = img[240, 320]
        np.testing.assert_array_equal(centre, expected_color(HEIGHTS[zone], config))
        assert np.mean(np.all(img == centre, axis=2)) > 0.99  # the patch lands in the zone (a wrong pose would not)
    cloud_pub.publish(point_cloud_msg(points, stamp + 1.0, 'camera_front'))  # neither frame: refused, counted
    r.wait(lambda: r.node.rejected == 1, 'the refused cloud')
    assert len(out['dig']) == 1


def test_cropper_core_drops_clouds_without_joint_states():
    c = ElevationCropper(CropperConfig(max_pending=2, max_joint_gap_s=0.2,
                                       elevation=ElevationMapConfig(image_height=24, image_width=32)))
    pts = np.zeros((1, 3), np.float32)
    assert c.add_swing(10.0, 0.0) == [] and c.add_swing(11.0, 0.2) == []  # a 1 s gap
    assert c.add_cloud(10.5, pts, 'lidar') == []  # between two states too far apart
    assert c.dropped == {'no_joint_state': 1}
    assert len(c.add_cloud(11.0, pts, 'lidar')) == 1  # exactly at a state
    for t in (12.0, 12.1, 12.2):  # newer than any joint state: wait, at most 2
        c.add_cloud(t, pts, 'lidar')
    assert c.pending == 2 and c.dropped['waited_too_long'] == 1
    assert c.add_swing(12.0, 0.2) == [] and c.pending == 2  # both still newer than every state
    done = c.add_swing(12.15, 0.3)
    assert [r.stamp for r in done] == [12.1] and done[0].swing == pytest.approx(0.2 + 0.1 / 0.15 * 0.1)
    done = c.add_swing(12.3, 0.4)
    assert [r.stamp for r in done] == [12.2] and done[0].swing == pytest.approx(0.3 + 0.05 / 0.15 * 0.1)
    assert c.pending == 0 and set(done[0].images) == {'dig', 'dump'} and done[0].images['dig'].shape == (24, 32, 3)
    with pytest.raises(ValueError, match='neither'):
        c.add_cloud(13.0, pts, 'base_link')


def test_cropper_parameters_default_to_the_machine_files():
    path = ROOT / 'params' / 'ros' / 'elevation_map_cropper.yaml'
    params = yaml.safe_load(path.read_text())['elevation_map_cropper']['ros__parameters']
    assert set(params) == {name for name, *_ in emc.PARAMETERS}
    config = emc.check_parameters(params)
    assert config.elevation == load_sensors_config().elevation
    assert config.dig_zone == TERRAIN.dig_zone and config.dump_zone == TERRAIN.dump_zone
    with pytest.raises(ValueError, match='dig_zone'):
        emc.check_parameters({**params, 'dig_zone': [7.0, 0.0, 3.0]})
    with pytest.raises(ValueError, match='colormap'):
        emc.check_parameters({**params, 'colormap': 'rainbowish'})


def preprocessor_rig(rigs, **params) -> tuple[Rig, list[Image]]:
    tag = f'/pp{uuid.uuid4().hex[:10]}'
    r = rigs(cp.CameraPreprocessor, [], input_topic=f'{tag}/in', output_topic=f'{tag}/out', **params)
    got: list[Image] = []
    r.test.create_subscription(Image, f'{tag}/out', got.append, RELIABLE)
    return r, got


@pytest.mark.parametrize('kind', ['rgb8', 'bgr8', 'png', 'jpeg'])
def test_preprocessor_resizes_image_and_compressed_image_inputs(rigs, kind):
    compressed = kind in ('png', 'jpeg')
    r, got = preprocessor_rig(rigs, input_type='compressed' if compressed else 'raw', height=48, width=64,
                              sensor_qos='reliable')
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (100, 150, 3), dtype=np.uint8)
    topic = r.node.get_parameter('input_topic').value
    pub = r.test.create_publisher(CompressedImage if compressed else Image, topic, RELIABLE)
    r.wait(lambda: pub.get_subscription_count() and r.node._pub.get_subscription_count(), 'the preprocessor')
    if compressed:
        msg = compressed_image_msg(rgb, 55.25, kind, 95)
    else:
        msg = image_msg(rgb if kind == 'rgb8' else rgb[..., ::-1], 55.25, 'camera_front')
        msg.encoding = kind
    pub.publish(msg)
    r.wait(lambda: got, 'the preprocessed image')
    out = got[0]
    assert (out.height, out.width, out.encoding) == (48, 64, 'rgb8') and out.header.stamp == to_time(55.25)
    decoded = rgb if kind != 'jpeg' else image_array(msg)  # JPEG is lossy: compare with what it decodes to
    np.testing.assert_array_equal(image_array(out), cv2.resize(decoded, (64, 48), interpolation=cv2.INTER_AREA))
    assert r.node.frames_out == 1 and r.node.rejected == 0


def test_preprocessor_refuses_undecodable_frames_and_defaults_to_sensor_qos(rigs):
    r, got = preprocessor_rig(rigs, input_type='raw', sensor_qos='best_effort')
    assert r.node._pub.qos_profile.reliability == qos_profile_sensor_data.reliability
    pub = r.test.create_publisher(Image, r.node.get_parameter('input_topic').value, qos_profile_sensor_data)
    r.wait(lambda: pub.get_subscription_count(), 'the preprocessor')
    bad = image_msg(np.zeros((4, 4, 3), np.uint8), 1.0)
    bad.encoding = '32FC1'
    pub.publish(bad)
    r.wait(lambda: r.node.rejected == 1, 'the refused frame')
    assert not got and r.node.frames_out == 0


def test_preprocessing_matches_the_policy_and_the_params_file():
    from exact.policy.normalize import prepare_image
    rgb = np.random.default_rng(2).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    np.testing.assert_array_equal(preprocess_image(rgb, 240, 320), prepare_image(rgb, 240, 320))
    assert preprocess_image(rgb, 480, 640) is rgb
    path = ROOT / 'params' / 'ros' / 'camera_preprocessor.yaml'
    params = yaml.safe_load(path.read_text())['camera_preprocessor']['ros__parameters']
    assert set(params) == {name for name, *_ in cp.PARAMETERS}
    pre, cls = cp.check_parameters(params)
    assert (pre.height, pre.width, cls.__name__) == (480, 640, 'CompressedImage')
    with pytest.raises(ValueError, match='height'):
        cp.check_parameters({**params, 'height': 4})


def key(msg) -> tuple[int, int]:
    """A message's header stamp as (sec, nanosec)."""
    return msg.header.stamp.sec, msg.header.stamp.nanosec


def test_cropper_rebuilds_the_simulators_own_maps_from_its_lidar_frame_points():
    """sim_excavator publishes LiDAR-frame points and its own elevation maps; the cropper, fed the points and the
    joint states, must produce the same images (paper_linear: no encoder noise, so the measured swing is exact)."""
    sim_ns, crop_ns = f'/sc{uuid.uuid4().hex[:8]}', f'/cc{uuid.uuid4().hex[:8]}'
    sim_remaps = [a for t in schema.TOPICS for a in ('-r', f'{t}:={sim_ns}{t}')]
    crop_remaps = ['-r', f'{schema.LIDAR_POINTS}:={sim_ns}{schema.LIDAR_POINTS}',
                   '-r', f'{schema.JOINT_STATES}:={sim_ns}{schema.JOINT_STATES}',
                   '-r', f'{schema.ELEVATION_DIG}:={crop_ns}{schema.ELEVATION_DIG}',
                   '-r', f'{schema.ELEVATION_DUMP}:={crop_ns}{schema.ELEVATION_DUMP}']
    with RosContext() as ros:
        sim = SimExcavator(context=ros.context, cli_args=['--ros-args', *sim_remaps], parameter_overrides=[
            Parameter(k, value=v) for k, v in dict(valve_model='paper_linear', lockstep=True, sensors='render',
                                                   resolution=[60, 80], lidar_beams=[24, 256], sensor_qos='reliable',
                                                   wait_for_subscribers=2).items()])
        crop = emc.ElevationMapCropper(context=ros.context, cli_args=['--ros-args', *crop_remaps],
                                       parameter_overrides=[Parameter('image_height', value=60),
                                                            Parameter('image_width', value=80),
                                                            Parameter('sensor_qos', value='reliable')])
        for n in (sim, crop):
            ros.executor.add_node(n)
            ros.nodes.append(n)
        test = ros.node('compare_test')
        own: list[Image] = []
        rebuilt: list[Image] = []
        joints: list[JointState] = []
        test.create_subscription(Image, f'{sim_ns}{schema.ELEVATION_DIG}', own.append, RELIABLE)
        test.create_subscription(Image, f'{crop_ns}{schema.ELEVATION_DIG}', rebuilt.append, RELIABLE)
        test.create_subscription(JointState, f'{sim_ns}{schema.JOINT_STATES}', joints.append, RELIABLE)
        pub = test.create_publisher(ValveCommand, f'{sim_ns}{schema.VALVE_CMD}', 10)
        ros.spin_until(lambda: pub.get_subscription_count() and crop._pubs['dig'].get_subscription_count()
                       and sim._pubs[schema.LIDAR_POINTS].get_subscription_count() and joints, TIMEOUT,
                       'the graph to match and the initial state')
        for k in range(3):  # swing and boom move: the LiDAR pose changes every step
            n = len(joints)
            pub.publish(valve_msg([NEUTRAL + 6000, NEUTRAL + 3000, NEUTRAL, NEUTRAL], 0.0))
            ros.spin_until(lambda n=n: len(joints) > n, TIMEOUT, f'step {k + 1}')
        stepped = {key(m) for m in joints[-3:]}
        ros.spin_until(lambda: stepped <= {key(m) for m in rebuilt} and stepped <= {key(m) for m in own}, TIMEOUT,
                       'the maps of the three steps')
    mine = {key(m): m for m in own}
    theirs = {key(m): m for m in rebuilt}
    for stamp in stepped:
        np.testing.assert_array_equal(image_array(mine[stamp]), image_array(theirs[stamp]))
    assert len({bytes(mine[s].data) for s in stepped}) == 3  # the maps change as the arm moves
