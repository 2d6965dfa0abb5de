"""elevation_map_cropper: LiDAR PointCloud2 -> dig/dump elevation images (a thin wrapper of exact.io.cropper).

Topics (the schema's; remap with ``--ros-args -r /lidar/points:=...``): ``/lidar/points`` (PointCloud2 with
FLOAT32 x, y, z) and ``/excavator/joint_states`` in, ``/elevation/dig`` and ``/elevation/dump`` (rgb8 Image,
``image_height`` x ``image_width``, stamped with the cloud's stamp, frame ``world_frame``) out, all with the sensor
QoS (``sensor_qos``). The images are what the policy reads for its dig/dump streams: the colour maps of
``exact.world.elevation`` (heights ``z_min`` .. ``z_max`` through ``colormap``), as recorded in the bags.

Frames: a cloud whose frame id is ``world_frame`` ('map') is cropped as it is; one in ``lidar_frame`` ('lidar',
what sim_excavator and the recorded bags publish, the sensor turning with the cab) is moved to the world with the
transform ``world_frame <- lidar_frame`` at the cloud's stamp from ``/tf`` and ``/tf_static`` (``use_tf``; what
sim_excavator or state_publisher publish), or, while no transforms join the two frames, with the LiDAR mount of
``machine_file`` and the swing joint interpolated between joint states (see exact.io.cropper). A cloud in another
frame, or without transforms / joint states around its stamp, is counted and logged, never silently dropped.
``/diagnostics`` every second: clouds cropped (by pose source), refused, dropped. Zones and map settings default to
params/machine/worksite.yaml and sensors.yaml.
"""

from __future__ import annotations

from collections import OrderedDict

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Image, JointState, PointCloud2
from tf2_msgs.msg import TFMessage

from exact.data import schema
from exact.io.cropper import CropperConfig, CropResult, ElevationCropper
from exact.machine.frames import TransformBuffer
from exact.machine.params import load_excavator
from exact.world.elevation import ElevationMapConfig
from exact.world.worksite import load_sensors_config, load_worksite_config
from exact.world.zones import ZoneBox
from exact_ros.convert import image_msg, joint_positions, point_cloud_array, stamp_seconds
from exact_ros.diagnostics import OK, WARN, Counts, Diagnostics
from exact_ros.node_main import run_node
from exact_ros.tf import LATCHED_QOS, TF_QOS, add_to_buffer

QOS_NAMES = ('best_effort', 'reliable')
_E = load_sensors_config().elevation
_T = load_worksite_config().terrain
_C = CropperConfig(dig_zone=_T.dig_zone, dump_zone=_T.dump_zone, elevation=_E)
_ZONE_FIELDS = ('center_x', 'center_y', 'length', 'width', 'yaw')
_MAP_FIELDS = ('resolution', 'reduce', 'fill_iterations', 'image_height', 'image_width', 'z_min', 'z_max', 'colormap',
               'empty_color', 'interpolation')


def _zone(z: ZoneBox) -> list[float]:
    return [float(getattr(z, f)) for f in _ZONE_FIELDS]


#: (name, default, description with units). All read-only (they shape the maps); defaults from the params files.
PARAMETERS: tuple[tuple[str, object, str], ...] = (
    ('dig_zone', _zone(_C.dig_zone), 'dig zone box: center_x, center_y [m], length (image up), width [m], yaw [rad]'),
    ('dump_zone', _zone(_C.dump_zone), 'dump zone box: center_x, center_y [m], length, width [m], yaw [rad]'),
    ('resolution', _E.resolution, 'grid cell size [m]'),
    ('reduce', _E.reduce, "height of a cell from its points: 'max', 'mean' or 'min'"),
    ('fill_iterations', _E.fill_iterations, 'rings of empty cells filled from their neighbours'),
    ('image_height', _E.image_height, 'output image height [px]'),
    ('image_width', _E.image_width, 'output image width [px]'),
    ('z_min', _E.z_min, 'height drawn with the first colour [m]'),
    ('z_max', _E.z_max, 'height drawn with the last colour [m]'),
    ('colormap', _E.colormap, 'cv2 colour map name (jet, turbo, ...)'),
    ('empty_color', list(_E.empty_color), 'RGB of cells without points [0..255]'),
    ('interpolation', _E.interpolation, "'linear' or 'nearest' when stretching the grid to the image"),
    ('world_frame', _C.world_frame, 'frame id of world-frame clouds (and of the output images)'),
    ('lidar_frame', _C.lidar_frame, 'frame id of LiDAR-frame clouds (moved to the world with the swing)'),
    ('max_joint_gap_s', _C.max_joint_gap_s, 'swing interpolated only between joint states this close [s]'),
    ('max_pending', _C.max_pending, 'LiDAR-frame clouds that may wait for a newer joint state'),
    ('machine_file', '', "excavator parameters with the LiDAR mount; '' = params/machine/excavator_21t.yaml"),
    ('sensor_qos', 'best_effort', "'best_effort' (qos_profile_sensor_data) or 'reliable' (depth 10), in and out"),
    ('use_tf', True, 'LiDAR pose from /tf and /tf_static when they join lidar_frame to world_frame (else the '
                     'machine_file mount and the swing)'),
)


def check_parameters(p: dict) -> CropperConfig:
    """The CropperConfig of parameter values ``p``; ValueError naming the parameter if one is wrong."""
    if p['sensor_qos'] not in QOS_NAMES:
        raise ValueError(f"parameter sensor_qos: {p['sensor_qos']!r} is not one of {list(QOS_NAMES)}")
    zones = {}
    for name in ('dig_zone', 'dump_zone'):
        values = list(p[name])
        if len(values) != 5:
            raise ValueError(f'parameter {name}: need 5 values {list(_ZONE_FIELDS)}, got {values}')
        try:
            zones[name] = ZoneBox(*(float(v) for v in values))
        except ValueError as exc:
            raise ValueError(f'parameter {name}: {exc}') from exc
    try:
        elevation = ElevationMapConfig(**{f: tuple(p[f]) if f == 'empty_color' else p[f] for f in _MAP_FIELDS})
    except ValueError as exc:
        raise ValueError(f'parameters {list(_MAP_FIELDS)}: {exc}') from exc
    try:
        return CropperConfig(elevation=elevation, world_frame=p['world_frame'], lidar_frame=p['lidar_frame'],
                             max_joint_gap_s=p['max_joint_gap_s'], max_pending=p['max_pending'], **zones)
    except ValueError as exc:
        raise ValueError(f'parameters world_frame/lidar_frame/max_joint_gap_s/max_pending: {exc}') from exc


class ElevationMapCropper(Node):
    """The node; ``cropper`` is the core :class:`ElevationCropper`, ``published``/``rejected`` count clouds."""

    def __init__(self, **kwargs) -> None:
        super().__init__('elevation_map_cropper', **kwargs)
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text, read_only=True))
        p = {name: self.get_parameter(name).value for name, *_ in PARAMETERS}
        config = check_parameters(p)
        machine = load_excavator(p['machine_file'] or None)
        tf = TransformBuffer(max_gap_s=config.max_joint_gap_s) if p['use_tf'] else None
        self.cropper = ElevationCropper(config, machine, tf)
        qos = qos_profile_sensor_data if p['sensor_qos'] == 'best_effort' else QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.published = self.rejected = 0
        self._dropped = 0
        self._stamps: OrderedDict[float, object] = OrderedDict()  # cloud stamp [s] -> its exact header stamp
        self._pubs = {'dig': self.create_publisher(Image, schema.ELEVATION_DIG, qos),
                      'dump': self.create_publisher(Image, schema.ELEVATION_DUMP, qos)}
        self.create_subscription(PointCloud2, schema.LIDAR_POINTS, self._on_cloud, qos)
        self.create_subscription(JointState, schema.JOINT_STATES, self._on_joints, qos)
        self.tf_refused = 0
        if tf is not None:
            self.create_subscription(TFMessage, schema.TF, lambda m: self._on_tf(m, False), TF_QOS)
            self.create_subscription(TFMessage, schema.TF_STATIC, lambda m: self._on_tf(m, True), LATCHED_QOS)
        self._counts = Counts()
        self.diagnostics = Diagnostics(self, 'elevation maps', 'lidar', self._report)
        e = config.elevation
        self.get_logger().info(f'{schema.LIDAR_POINTS} -> {schema.ELEVATION_DIG}, {schema.ELEVATION_DUMP} '
                               f'{e.image_height}x{e.image_width}, cells {e.resolution} m; frames '
                               f'{config.world_frame!r} as is, {config.lidar_frame!r} with the swing')

    def _on_joints(self, msg: JointState) -> None:
        try:
            swing = float(joint_positions(msg)[0])
            self._publish(self.cropper.add_swing(stamp_seconds(msg), swing))
        except ValueError as exc:
            self.get_logger().warning(f'joint state refused: {exc}', throttle_duration_sec=1.0)

    def _on_tf(self, msg: TFMessage, static: bool) -> None:
        refused = add_to_buffer(self.cropper.tf, msg, static)
        if refused:
            self.tf_refused += refused
            self.get_logger().warning(f'{refused} transforms refused ({self.tf_refused} so far)',
                                      throttle_duration_sec=1.0)
        self._publish(self.cropper.drain())

    def _report(self) -> tuple[bytes, str, dict]:
        c = self.cropper
        dropped = sum(c.dropped.values())
        new = {k: self._counts.delta(k, v) for k, v in (('published', self.published), ('refused', self.rejected),
                                                         ('dropped', dropped))}
        values = {'clouds_cropped': self.published, 'clouds_refused': self.rejected, 'pending': c.pending,
                  **{f'pose_{k}': v for k, v in c.poses.items()}, **{f'dropped_{k}': v for k, v in c.dropped.items()},
                  'transforms_refused': self.tf_refused}
        if new['refused'] or new['dropped']:
            return WARN, f"in the last period: {new['refused']} refused, {new['dropped']} dropped clouds", values
        return OK, f"{new['published']} clouds cropped in the last period", values

    def _on_cloud(self, msg: PointCloud2) -> None:
        try:
            points = point_cloud_array(msg)
            self._stamps[stamp_seconds(msg)] = msg.header.stamp
            while len(self._stamps) > self.cropper.config.max_pending + 1:
                self._stamps.popitem(last=False)
            self._publish(self.cropper.add_cloud(stamp_seconds(msg), points, msg.header.frame_id))
        except ValueError as exc:
            self.rejected += 1
            self.get_logger().warning(f'point cloud refused ({self.rejected} so far): {exc}',
                                      throttle_duration_sec=1.0)
        dropped = sum(self.cropper.dropped.values())
        if dropped != self._dropped:
            self._dropped = dropped
            self.get_logger().warning(f'clouds dropped for want of joint states: {dict(self.cropper.dropped)}',
                                      throttle_duration_sec=1.0)

    def _publish(self, results: list[CropResult]) -> None:
        frame = self.cropper.config.world_frame
        for r in results:
            stamp = self._stamps.pop(r.stamp, None)
            for zone, image in r.images.items():
                out = image_msg(image, r.stamp, frame)
                if stamp is not None:
                    out.header.stamp = stamp  # exactly the cloud's stamp (seconds as float lose nanoseconds)
                self._pubs[zone].publish(out)
            self.published += 1


def main(args=None) -> int:
    return run_node(ElevationMapCropper, 'elevation_map_cropper', args)


if __name__ == '__main__':
    raise SystemExit(main())
