"""sim_excavator: the simulated excavator for offline pretesting (a thin wrapper of exact.io.simulated).

Commands (``command_source``): ``valve_topic`` (ValveCommand on /excavator/valve_cmd), ``can`` (valve frames of
the autonomy PC decoded with ``exact.bridge.ValveCodec`` on the python-can bus ``can_interface:can_channel``, e.g.
what can_bridge sends; other frames are counted by the codec and ignored) or ``joint_target`` (JointState on
/excavator/joint_target, tracked by ``exact.control.servo.JointTracker``). The valves act through the valve model
``valve_model`` (a plant name, default 'realistic' as every simulator here, or a fitted YAML); a command older
than ``command_timeout_s`` gives neutral.

Stepping: real-time (default): a timer every control period (0.1 s) applies the held command for one period and
publishes the new state (the first tick publishes the initial state). ``lockstep``: every received command applies
one step at once and publishes the new state; the initial state is published when /excavator/joint_states has
``wait_for_subscribers`` subscribers. Lockstep makes runs deterministic (replay equivalence tests).

Frames (``publish_tf``, on by default: the simulator is the machine, so it is its own state_publisher, the same
code ``exact_ros.tf.RobotStatePublisher``): ``/robot_description`` (URDF), ``/tf_static`` and ``/tf`` of the four
joints with each joint state's stamp; with ``sensors: render``, ``/camera/front/camera_info`` beside the camera
(frame ``camera_front_optical``). ``/diagnostics`` every second: steps, refused commands, timeouts, overruns.

Outputs, stamped with the node clock at the step (all messages of a step share one stamp):
/excavator/joint_states (reliable, depth 10; measured positions and velocities), /excavator/oil_temperature
(sensor_msgs/Temperature [degC], reliable, depth 10; the virtual excavator's oil, exact.sim.oil: held at the 50 degC
thermostat, where the realistic plant's gains are those of its file), /excavator/payload (std_msgs/Float64, the soil
in the bucket [m^3], as an onboard weighing system; no header: the step's stamp is its receive time) and, by
``sensors``:
``render``: /camera/front/image_raw/compressed (JPEG), /lidar/points (LiDAR frame 'lidar', every ``lidar_every``
steps) and /elevation/dig, /elevation/dump (unless ``publish_elevation`` is false: then elevation_map_cropper makes
them from /lidar/points); ``replay``: the topics ``replay_topics`` of the recorded episode ``replay_bag``, the bag's
frame of step k at step k (its last frames repeat after its end), re-stamped. Sensor streams use ``sensor_qos``.
Topics are the schema's; remap them with ``--ros-args -r``.

Simulated remote control (``rc_mode``, on the same bus; ``exact.bridge.rc.SimulatedRC``): ``off``; ``hold``: the
enable held from the start (never a press, so the bridge never arms: each arming needs a press seen after a
release); ``on_ready``: released until the bridge is ready (its BridgeHeartbeat frames are on the bus), then
pressed - how the demo arms. RcCommand + RcStatus frames every 20 ms;
the levers follow ``~/rc_levers`` (ValveCommand; a lever past the bridge's threshold takes over), the enable
``~/rc_enable`` (std_srvs/SetBool).
"""

from __future__ import annotations

import time

import can
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CompressedImage, Image, JointState, PointCloud2, Temperature
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

from exact.bridge import STATE_DISARMED, Heartbeat, ValveCodec, ValveFrame
from exact.bridge.rc import SimulatedRC
from exact.data import schema
from exact.data.bagio import BagError
from exact.io.images import camera_intrinsics
from exact.io.simulated import SimMachineConfig, SimulatedMachine
from exact.machine.frames import FRAME_CAMERA_OPTICAL, frame_tree
from exact_msgs.msg import ValveCommand
from exact_ros.convert import (
    compressed_image_msg,
    from_time,
    image_msg,
    joint_positions,
    joint_state_msg,
    message_class,
    point_cloud_msg,
    valve_values,
)
from exact_ros.diagnostics import OK, WARN, Counts, Diagnostics
from exact_ros.node_main import run_node
from exact_ros.tf import RobotStatePublisher, camera_info_msg

SOURCES = ('valve_topic', 'can', 'joint_target')
RC_MODES = ('off', 'hold', 'on_ready')
QOS_NAMES = ('best_effort', 'reliable')
#: bad parameters or inputs at construction: logged as ``start failed``, exit 1 (here and in the ``container``)
STARTUP_ERRORS = (ValueError, OSError, BagError, can.CanError)
_D = SimMachineConfig()
_MAX_RX_PER_POLL = 256
#: (name, default, description with units, dynamic typing: the default is an empty list). All read-only; the
#: defaults of the simulated machine are SimMachineConfig's (exact.io.simulated), the others live here only.
PARAMETERS: tuple[tuple[str, object, str, bool], ...] = (
    ('valve_model', _D.valve_model, "valve model: plant name in params/plants ('realistic', 'paper_linear' = Eq. 1) "
                                    'or YAML', False),
    ('command_source', 'valve_topic', "'valve_topic' (/excavator/valve_cmd), 'can' (valve frames on the bus) or "
                                      "'joint_target' (/excavator/joint_target, tracked)", False),
    ('lockstep', False, 'step once per received command (deterministic) instead of a 10 Hz timer', False),
    ('command_timeout_s', _D.command_timeout_s, 'commands older than this since receipt -> neutral; 0 = hold [s]',
     False),
    ('initial_joints', list(_D.initial_joints), 'start joints swing, boom, stick, bucket [rad]; [] = replay bag '
                                                'first state / rest pose', True),
    ('sensors', _D.sensors, "'none', 'render' (virtual camera, LiDAR, elevation) or 'replay' (replay_bag)", False),
    ('replay_bag', _D.replay_bag, 'recorded episode whose sensor frames are replayed (sensors: replay)', False),
    ('replay_topics', list(_D.replay_topics), 'topics replayed from replay_bag', False),
    ('resolution', list(_D.resolution), 'rendered camera and elevation images: height, width [px]', False),
    ('lidar_beams', list(_D.lidar_beams), 'rendered LiDAR channels, azimuth samples; [] = params/machine/sensors.yaml',
     True),
    ('lidar_every', _D.lidar_every, 'rendered /lidar/points every this many steps; 0 = never [steps]', False),
    ('publish_elevation', _D.elevation, 'render /elevation/dig and /elevation/dump (false: leave to the cropper)',
     False),
    ('jpeg_quality', 90, 'JPEG quality of the rendered camera [1..100]', False),
    ('seed', _D.seed, 'seed of the sensor noise', False),
    ('sensor_qos', 'best_effort', "sensor streams: 'best_effort' (qos_profile_sensor_data) or 'reliable' (depth 10)",
     False),
    ('wait_for_subscribers', 1, 'lockstep: joint-state subscribers needed before the initial state is published',
     False),
    ('can_interface', 'virtual', 'python-can interface (command_source: can)', False),
    ('can_channel', 'can0', 'CAN channel (command_source: can)', False),
    ('dbc_file', '', "DBC file; '' = params/can/exact_excavator.dbc", False),
    ('can_poll_rate_hz', 200.0, 'CAN receive polling rate (0, 2000] [Hz]', False),
    ('rc_mode', 'off', "simulated remote control on the bus: 'off', 'hold' (enable held) or 'on_ready' (enable "
                       "pressed once the bridge's heartbeat is seen)", False),
    ('publish_tf', True, '/robot_description, /tf_static and /tf of the joints (the machine is its own '
                         'state_publisher)', False),
)


def check_parameters(p: dict) -> SimMachineConfig:
    """The SimMachineConfig of parameter values ``p``; ValueError naming the parameter if one is wrong."""
    for name, allowed in (('command_source', SOURCES), ('sensor_qos', QOS_NAMES), ('rc_mode', RC_MODES)):
        if p[name] not in allowed:
            raise ValueError(f'parameter {name}: {p[name]!r} is not one of {list(allowed)}')
    if not 1 <= p['jpeg_quality'] <= 100:
        raise ValueError(f"parameter jpeg_quality: {p['jpeg_quality']} must lie in [1, 100]")
    if not 0 < p['can_poll_rate_hz'] <= 2000:
        raise ValueError(f"parameter can_poll_rate_hz: {p['can_poll_rate_hz']} must lie in (0, 2000] [Hz]")
    if p['wait_for_subscribers'] < 0:
        raise ValueError(f"parameter wait_for_subscribers: {p['wait_for_subscribers']} must be >= 0")
    values = dict(
        valve_model=p['valve_model'], command='joint_target' if p['command_source'] == 'joint_target' else 'valve',
        command_timeout_s=float(p['command_timeout_s']), sensors=p['sensors'], replay_bag=p['replay_bag'],
        replay_topics=tuple(p['replay_topics']), lidar_every=int(p['lidar_every']),
        elevation=bool(p['publish_elevation']), seed=int(p['seed']))
    for name in ('initial_joints', 'resolution', 'lidar_beams'):
        try:
            values[name] = tuple(float(v) if name == 'initial_joints' else int(v) for v in (p[name] or ()))
        except (TypeError, ValueError) as exc:
            raise ValueError(f'parameter {name}: {p[name]!r} is not a list of numbers') from exc
    try:
        return SimMachineConfig(**values)
    except ValueError as exc:
        raise ValueError(f'parameter {exc}') from exc


class SimExcavator(Node):
    """The node; ``machine`` is the core :class:`SimulatedMachine`, ``rejected`` counts refused commands."""

    def __init__(self, **kwargs) -> None:
        super().__init__('sim_excavator', **kwargs)
        for name, default, text, dynamic in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text, read_only=True,
                                                                      dynamic_typing=dynamic))
        p = {name: self.get_parameter(name).value for name, *_ in PARAMETERS}
        self.machine = SimulatedMachine(check_parameters(p))
        self.lockstep = bool(p['lockstep'])
        self.rejected = 0
        self._p = p
        self._bus: can.BusABC | None = None
        self._started = False
        self._replay_end_logged = False
        qos = qos_profile_sensor_data if p['sensor_qos'] == 'best_effort' else QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self._joints_pub = self.create_publisher(JointState, schema.JOINT_STATES, reliable)
        self._oil_pub = self.create_publisher(Temperature, schema.OIL_TEMPERATURE, reliable)
        self._payload_pub = self.create_publisher(Float64, schema.PAYLOAD, reliable)
        self._pubs = {}
        c = self.machine.config
        if c.sensors == 'render':
            self._pubs[schema.CAMERA_FRONT] = self.create_publisher(CompressedImage, schema.CAMERA_FRONT, qos)
            if c.lidar_every > 0:
                self._pubs[schema.LIDAR_POINTS] = self.create_publisher(PointCloud2, schema.LIDAR_POINTS, qos)
            if c.elevation:
                for topic in (schema.ELEVATION_DIG, schema.ELEVATION_DUMP):
                    self._pubs[topic] = self.create_publisher(Image, topic, qos)
        elif c.sensors == 'replay':
            replay = self.machine.replay
            self._replay_classes = {t: message_class(m) for t, m in replay.types.items()}
            for topic, cls in self._replay_classes.items():
                self._pubs[topic] = self.create_publisher(cls, topic, qos)
            if replay.missing:
                self.get_logger().warning(f'replay bag {c.replay_bag} lacks {replay.missing}: not published')
        source = p['command_source']
        if source == 'valve_topic':
            self.create_subscription(ValveCommand, schema.VALVE_CMD, self._on_valve, reliable)
        elif source == 'joint_target':
            self.create_subscription(JointState, schema.JOINT_TARGET, self._on_target, reliable)
        if source == 'can' or p['rc_mode'] != 'off':
            self._codec = ValveCodec(p['dbc_file'] or None)
            self._bus = can.Bus(interface=p['can_interface'], channel=p['can_channel'], receive_own_messages=False)
            self.create_timer(1.0 / p['can_poll_rate_hz'], self._on_can_poll)
        self.rc: SimulatedRC | None = None
        if p['rc_mode'] != 'off':
            self.rc = SimulatedRC(self._codec)
            self.rc.enable = p['rc_mode'] == 'hold'
            self._rc_pressed_at = self._rc_released_at = -1e9
            self.create_subscription(ValveCommand, '~/rc_levers', self._on_rc_levers, reliable)
            self.create_service(SetBool, '~/rc_enable', self._on_rc_enable)
            self.create_timer(self.rc.period_s, self._on_rc, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.state = RobotStatePublisher(self, frame_tree(self.machine.sim.machine)) if p['publish_tf'] else None
        if c.sensors == 'render':
            from sensor_msgs.msg import CameraInfo
            self._info_pub = self.create_publisher(CameraInfo, schema.CAMERA_INFO, qos)
            self._k = camera_intrinsics(*c.resolution)
        self.overruns = 0
        self._counts = Counts()
        self.diagnostics = Diagnostics(self, 'simulated machine', 'sim', self._report)
        if self.lockstep:
            self._wait_timer = self.create_timer(0.02, self._publish_initial_when_matched)
        else:
            self.create_timer(self.machine.dt, self._on_tick)
        where = f"{p['can_interface']}:{p['can_channel']}" if source == 'can' else source
        self.get_logger().info(f"valve model {self.machine.sim.plant.name or c.valve_model}, commands from {where}, "
                               f"{'lockstep' if self.lockstep else 'real-time'}, sensors {c.sensors}"
                               + (f' from {c.replay_bag}' if c.sensors == 'replay' else ''))

    # ------------------------------------------------------------------ inputs
    def _now(self) -> Time:
        return self.get_clock().now().to_msg()

    def _command(self, values, what: str) -> None:
        stamp = self._now()
        try:
            self.machine.submit(values, from_time(stamp))
        except ValueError as exc:
            self.rejected += 1
            self.get_logger().warning(f'{what} refused ({self.rejected} so far): {exc}', throttle_duration_sec=1.0)
            return
        if self.lockstep:
            self.machine.step(from_time(stamp))
            self._publish(stamp)

    def _on_valve(self, msg: ValveCommand) -> None:
        self._command(valve_values(msg), 'valve command')

    def _on_target(self, msg: JointState) -> None:
        try:
            target = joint_positions(msg)
        except ValueError as exc:
            self.rejected += 1
            self.get_logger().warning(f'joint target refused: {exc}', throttle_duration_sec=1.0)
            return
        self._command(target, 'joint target')

    def _on_can_poll(self) -> None:
        try:
            for _ in range(_MAX_RX_PER_POLL):
                if (frame := self._bus.recv(timeout=0.0)) is None:
                    break
                decoded = self._codec.decode(frame)
                if isinstance(decoded, ValveFrame) and decoded.kind == 'valve' and self._p['command_source'] == 'can':
                    self._command(decoded.values, 'CAN valve frame')
                elif isinstance(decoded, Heartbeat) and self.rc is not None and self._p['rc_mode'] == 'on_ready':
                    self._operator_sees(decoded.state)
        except can.CanError as exc:
            self.get_logger().error(f'CAN receive failed: {exc}', throttle_duration_sec=1.0)

    def _operator_sees(self, state: int) -> None:
        """rc_mode on_ready: the simulated operator presses the enable when the bridge is ready, and after a
        disarm (e.g. the RC link stalled past the timeout) releases it and presses again, as a person would."""
        now = time.monotonic()
        if not self.rc.enable:
            if now - self._rc_released_at >= 0.1:
                self.rc.enable = True
                self._rc_pressed_at = now
                self.get_logger().info('simulated RC: bridge ready, autonomy enable pressed')
        elif state == STATE_DISARMED and now - self._rc_pressed_at > 0.5:
            self.rc.enable = False
            self._rc_released_at = now
            self.get_logger().warning('simulated RC: bridge disarmed, releasing the enable to press it again')

    def _on_rc(self) -> None:
        try:
            self.rc.send(self._bus, time.time())
        except (can.CanError, OSError) as exc:
            self.get_logger().error(f'simulated RC: send failed: {exc}', throttle_duration_sec=1.0)

    def _on_rc_levers(self, msg: ValveCommand) -> None:
        values = tuple(int(v) for v in valve_values(msg))
        if all(0 <= v <= 16380 for v in values):
            self.rc.levers = values
        else:
            self.get_logger().warning(f'~/rc_levers refused: {values} outside 0..16380', throttle_duration_sec=1.0)

    def _on_rc_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.rc.enable = bool(request.data)
        response.success, response.message = True, f"autonomy enable {'held' if self.rc.enable else 'released'}"
        return response

    # ------------------------------------------------------------------ stepping
    def _publish_initial_when_matched(self) -> None:
        if self._joints_pub.get_subscription_count() >= self._p['wait_for_subscribers']:
            self._wait_timer.cancel()
            self._publish(self._now())

    def _on_tick(self) -> None:
        t0 = time.perf_counter()
        stamp = self._now()
        if self._started:
            self.machine.step(from_time(stamp))
        self._started = True
        self._publish(stamp)
        spent = time.perf_counter() - t0
        if spent > self.machine.dt:
            self.overruns += 1
            self.get_logger().warning(f'step {self.machine.step_index} took {spent:.3f} s > {self.machine.dt} s '
                                      '(lower resolution or lidar_beams)', throttle_duration_sec=5.0)

    def _publish(self, stamp: Time) -> None:
        """Joint state and sensor frames of the current state, all with header stamp ``stamp``."""
        m = self.machine
        t = from_time(stamp)
        oil = Temperature(temperature=float(m.sim.oil_temperature))
        oil.header.frame_id = schema.FRAME_BASE
        msgs = [(self._joints_pub, joint_state_msg(m.measured, t, m.sim.qdot, schema.FRAME_BASE)), (self._oil_pub, oil)]
        frames = m.sensors()
        if frames.camera is not None:
            msgs.append((self._pubs[schema.CAMERA_FRONT],
                         compressed_image_msg(frames.camera, t, 'jpeg', self._p['jpeg_quality'], schema.FRAME_CAMERA)))
            msgs.append((self._info_pub, camera_info_msg(self._k, *frames.camera.shape[:2], FRAME_CAMERA_OPTICAL,
                                                         stamp)))
        if frames.points is not None:
            msgs.append((self._pubs[schema.LIDAR_POINTS], point_cloud_msg(frames.points, t, schema.FRAME_LIDAR)))
        for zone, topic in (('dig', schema.ELEVATION_DIG), ('dump', schema.ELEVATION_DUMP)):
            if zone in frames.elevation:
                msgs.append((self._pubs[topic], image_msg(frames.elevation[zone], t, schema.FRAME_MAP)))
        for topic, raw in frames.replayed.items():
            msgs.append((self._pubs[topic], deserialize_message(raw.data, self._replay_classes[topic])))
        for pub, msg in msgs:
            msg.header.stamp = stamp
            pub.publish(msg)
        self._payload_pub.publish(Float64(data=float(m.sim.payload)))
        if self.state is not None:
            self.state.publish_joints(m.measured, stamp)
        if m.replay_done and not self._replay_end_logged:
            self._replay_end_logged = True
            self.get_logger().info(f'replay bag ends at step {m.step_index}: its last frames repeat from here')

    def _report(self) -> tuple[bytes, str, dict]:
        m = self.machine
        new = {k: self._counts.delta(k, v) for k, v in (('rejected', self.rejected), ('timeouts', m.timeouts),
                                                         ('overruns', self.overruns))}
        bad = [f'{n} {k}' for k, n in new.items() if n]
        values = {'steps': m.step_index, 'refused_commands': self.rejected, 'command_timeouts': m.timeouts,
                  'step_overruns': self.overruns, 'command_source': self._p['command_source'],
                  'sensors': m.config.sensors, 'valve_model': m.config.valve_model,
                  'joints_rad': [round(float(v), 4) for v in m.measured]}
        level, message = (WARN, 'in the last period: ' + ', '.join(bad)) if bad else (OK, 'stepping')
        return level, message, values

    def destroy_node(self) -> None:
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None
        super().destroy_node()


def main(args=None) -> int:
    return run_node(SimExcavator, 'sim_excavator', args, STARTUP_ERRORS)


if __name__ == '__main__':
    raise SystemExit(main())
