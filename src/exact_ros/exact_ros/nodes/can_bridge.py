"""can_bridge: lifecycle node between ValveCommand topics and the excavator's CAN bus (a thin wrapper of exact.bridge).

Limits: the envelope, slew rates, watchdog, stamp windows, RC timeout and takeover threshold come from the
commissioning file (``safety_limits_file``, default params/can/safety_limits.yaml) read ONCE when the process
starts and checked against compiled-in maxima (``exact.bridge.limits``). Every parameter is read-only: set at
launch, never at run time; the safety ones may only narrow the commissioned limits (wider: configure fails,
naming the parameter), and a lifecycle reconfigure applies the same limits again.

Consent: the bridge arms only while the operator's remote control is fresh with its autonomy enable held
(RcStatus frame); arming happens on the enable's press (or ``~/arm`` while it is held and unused); release or RC
loss disarms; an RC lever past the takeover threshold hands the valves to the operator at once (state OPERATOR).
While not armed, a fresh RC command is forwarded (manual driving), else neutral. ``auto_arm`` (virtual bus only)
arms on activate once consent is present. One command source: after arming, the only publisher on
``command_topic`` is locked; a second one faults the bridge (neutral).

Clocks and threads: the control tick, the watchdog and the status run on steady timers, whatever ``use_sim_time``
says; ROS time only judges the command stamps. A reader thread takes frames off the bus (blocking ``recv``), counts
and drops frames of ids that are not ours, and queues ours (bounded); the control tick drains that queue (bounded
per tick) before it steps, so a flooded bus cannot delay the watchdog, and only the executor thread touches the
``ValveBridge``. Every exception on the bus path faults the bridge (neutral attempted) and the node keeps running;
every exit path (signal, exception, deactivate, cleanup) tries a final neutral and logs if it could not.
Status: ``~/status`` (BridgeStatus) and ``/diagnostics``.
"""

from __future__ import annotations

import collections
import gc
import threading
import time

import can
import rclpy
import rclpy.logging
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from exact.bridge import EventResult, FrameLogger, ValveBridge, ValveFrame
from exact.bridge.canlog import LOG_SUFFIXES
from exact.bridge.limits import SafetyLimits, load_limits, narrow
from exact_msgs.msg import BridgeStatus, ValveCommand
from exact_ros.convert import bridge_diagnostics, bridge_status_msg, from_time, valve_msg, valve_values
from exact_ros.node_main import autostart, init, shutdown_race, start, try_shutdown

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
#: (name, default, description with units). All read-only. Safety values: 0 / [] = the commissioned limit.
PARAMETERS: tuple[tuple[str, object, str], ...] = (
    ('can_interface', 'virtual', 'python-can interface: virtual (tests, one process only) or socketcan'),
    ('can_channel', 'can0', 'CAN channel: socketcan device, or any name on the virtual bus'),
    ('dbc_file', '', "DBC file; '' = the repository's params/can/exact_excavator.dbc"),
    ('safety_limits_file', '', "commissioning file, read once at start; '' = params/can/safety_limits.yaml"),
    ('control_rate_hz', 100.0, 'ValveCommand frame and safety tick rate (0, 1000] [Hz]'),
    ('envelope_min', [], 'narrower lowest command swing, boom, stick, bucket [counts]; [] = commissioned'),
    ('envelope_max', [], 'narrower highest command per joint [counts]; [] = commissioned'),
    ('slew_rate', [], 'narrower growth limit of |command - 8190| per joint [counts/s]; [] = commissioned'),
    ('watchdog_timeout_s', 0.0, 'narrower: commands older than this since receipt -> neutral [s]; 0 = commissioned'),
    ('max_stamp_age_s', 0.0, 'narrower: commands stamped longer ago at receipt are refused [s]; 0 = commissioned'),
    ('max_future_s', -1.0, 'narrower: commands stamped further ahead are refused [s]; -1 = commissioned'),
    ('rc_timeout_s', 0.0, 'narrower: RC frames older than this = RC lost [s]; 0 = commissioned'),
    ('takeover_threshold', 0, 'narrower: RC lever deflection that takes over [counts]; 0 = commissioned'),
    ('log_file', '', "bus log: .log (candump), .blf or .asc; '' = off"),
    ('status_rate_hz', 10.0, '~/status, /diagnostics and BridgeHeartbeat frame rate (0, 100] [Hz]'),
    ('auto_arm', False, 'arm on activate once the RC enable is held (can_interface virtual only)'),
    ('autostart', True, 'main() and container: configure and activate at start (false: leave it to a lifecycle '
                        'manager; node_main.autostart)'),
    ('command_topic', '/excavator/valve_cmd', 'ValveCommand input (reliable, depth 10)'),
    ('rc_topic', '/rc/valve_cmd', 'decoded remote-control frames, ValveCommand output'),
)
#: The narrowing safety parameters and their "unset" value (= their default: the commissioned limit).
_UNSET = {name: default for name, default, _ in PARAMETERS if name in (
    'envelope_min', 'envelope_max', 'slew_rate', 'watchdog_timeout_s', 'max_stamp_age_s', 'max_future_s',
    'rc_timeout_s', 'takeover_threshold')}
#: a bad commissioning file, or any error at construction, is a failed start (exit 1): no bus was opened
STARTUP_ERRORS = (Exception,)
_RX_QUEUE = 1024  # frames of our ids waiting for the control tick (oldest dropped, counted)
_MAX_RX_PER_TICK = 64  # frames handled per control tick (the RC sends 2 per 20 ms)


def check_parameters(p: dict, limits: SafetyLimits):
    """The SafetyConfig of parameter values ``p`` narrowing ``limits``; ValueError naming the parameter."""
    for name, hi in (('control_rate_hz', 1000.0), ('status_rate_hz', 100.0)):
        if not 0 < p[name] <= hi:
            raise ValueError(f'parameter {name}: {p[name]} must lie in (0, {hi}] [Hz]')
    if p['log_file'] and not p['log_file'].lower().endswith(LOG_SUFFIXES):
        raise ValueError(f"parameter log_file: {p['log_file']!r} must end in one of {LOG_SUFFIXES} or be ''")
    if p['auto_arm'] and p['can_interface'] != 'virtual':
        raise ValueError(f"parameter auto_arm: true is allowed only with can_interface virtual, not "
                         f"{p['can_interface']!r} (on the machine the operator arms with the RC enable)")
    wanted = {k: (None if p[k] == u else p[k]) for k, u in _UNSET.items()}
    try:
        return narrow(limits, wanted, 1.0 / p['control_rate_hz'])
    except ValueError as exc:
        if 'control_period_s' not in str(exc):
            raise
        raise ValueError(f'{exc} (control_period_s = 1 / control_rate_hz)') from exc


class CanBridge(LifecycleNode):
    """The lifecycle node; ``bridge`` (a ``ValveBridge``) and ``bus`` exist between configure and cleanup."""

    def __init__(self, **kwargs) -> None:
        super().__init__('can_bridge', **kwargs)
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(
                description=text, read_only=True, dynamic_typing=isinstance(default, list)))
        self.params = {name: self.get_parameter(name).value for name, *_ in PARAMETERS}
        self.limits = load_limits(self.params['safety_limits_file'] or None)  # once per process
        self.bridge: ValveBridge | None = None
        self.bus: can.BusABC | None = None
        self._log: FrameLogger | None = None
        self._active = False
        self._auto_arm_pending = False
        self._entities: list = []  # (destroy function, entity) of what configure created
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._tx_counter = (0, 0)  # the next ValveCommand / heartbeat counters, kept across cleanup/configure
        self._rx: collections.deque = collections.deque(maxlen=_RX_QUEUE)
        self._rx_ids: frozenset[int] = frozenset()
        self.rx_counts = {'other_id': 0, 'dropped': 0}  # written by the reader thread only (keys fixed)
        self._reader: threading.Thread | None = None
        self._stop = threading.Event()

    def _ros_now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------------ lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        p = self.params
        what = ''  # the errors of check_parameters name the parameter
        try:
            config = check_parameters(p, self.limits)
            what = f"log file {p['log_file']}: "
            self._log = FrameLogger(p['log_file']) if p['log_file'] else None
            what = f"DBC {p['dbc_file'] or '(default)'}: "
            self.bridge = ValveBridge(config, dbc_path=p['dbc_file'] or None, logger=self._log)
            # the rolling counters go on across a reconfigure (a receiver would see a restart as a step back)
            self.bridge._tx_counter, self.bridge._hb_counter = self._tx_counter
            what = f"bus {p['can_interface']}:{p['can_channel']}: "
            self.bus = can.Bus(interface=p['can_interface'], channel=p['can_channel'], receive_own_messages=False)
        except Exception as exc:  # any failure here fails the transition, with the reason
            self.get_logger().error(f'configure failed: {what}{exc}')
            self.close_bus('configure failed')
            return FAILURE
        self.bridge.send_neutral(self.bus, time.monotonic())
        # a full garbage collection of everything loaded so far is a pause of tens of ms in a large process (seen:
        # 57 ms, a 274 ms time to neutral): move what exists now out of the collector's reach
        gc.collect()
        gc.freeze()
        codec = self.bridge.codec
        self._rx_ids = frozenset(lay.frame_id for lay in (codec.rc, codec.rc_status, codec.valve, codec.heartbeat))
        self._stop.clear()
        self._reader = threading.Thread(target=self._read_bus, name='can_bridge_rx', daemon=True)
        self._reader.start()
        keep = self._entities.append
        self._status_pub = self.create_publisher(BridgeStatus, '~/status', 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._rc_pub = self.create_publisher(ValveCommand, p['rc_topic'], 10)
        for pub in (self._status_pub, self._diag_pub, self._rc_pub):
            keep((self.destroy_publisher, pub))
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        keep((self.destroy_subscription, self.create_subscription(ValveCommand, p['command_topic'], self._on_cmd, qos)))
        for name, action in (('arm', self._arm), ('disarm', self.bridge.disarm), ('estop', self._estop),
                             ('reset_estop', self.bridge.reset_estop), ('clear_fault', self.bridge.clear_fault)):
            keep((self.destroy_service, self.create_service(Trigger, f'~/{name}', self._trigger(name, action))))
        keep((self.destroy_timer, self.create_timer(1.0 / p['control_rate_hz'], self._on_control, clock=self._steady)))
        # the watchdog's own deadline: one tick just after the last accepted command expires, so neutral does not
        # wait for the next 10 ms tick (re-armed by every accepted command; cancelled when it has fired)
        self._deadline = self.create_timer(config.watchdog_timeout_s + 5e-4, self._on_deadline, clock=self._steady)
        self._deadline.cancel()
        keep((self.destroy_timer, self._deadline))
        keep((self.destroy_timer, self.create_timer(1.0 / p['status_rate_hz'], self._on_status, clock=self._steady)))
        self.get_logger().info(f"bus {p['can_interface']}:{p['can_channel']} open, DBC {codec.dbc_path}, limits "
                               f"{self.limits.source}, log {p['log_file'] or 'off'}; neutral frame sent")
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = True
        self.bridge.safety.arm_on_enable = True
        self._auto_arm_pending = bool(self.params['auto_arm'])
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self.bridge.safety.arm_on_enable = False
        self.bridge.send_neutral(self.bus, time.monotonic())
        self.get_logger().info('deactivated: disarmed, neutral frame sent')
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.close_bus('cleanup')
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.close_bus('shutdown')
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.close_bus('error')
        return SUCCESS

    def _exit_logger(self):
        # after SIGINT/SIGTERM the context is down: a logger without a rosout publisher
        return self.get_logger() if self.context.ok() else rclpy.logging.get_logger(f'{self.get_name()}.exit')

    def close_bus(self, reason: str) -> None:
        """Send a last neutral frame, then close bus and log and remove topics/services/timers (idempotent)."""
        self._active = False
        self._stop.set()
        log = self._exit_logger()
        if self.bridge is not None and self.bus is not None:
            sent = self.bridge.send_neutral(self.bus, time.monotonic())  # never raises
            if sent:
                log.info(f'{reason}: final neutral frame sent, bus closed')
            else:
                log.error(f'{reason}: final neutral frame NOT sent ({self.bridge.last_error or "no bus"}), bus closed')
        for destroy, entity in self._entities:
            try:
                destroy(entity)
            except Exception as exc:  # noqa: BLE001 - the context may be gone; the bus must still close
                log.warning(f'{reason}: could not destroy {entity}: {exc}')
        self._entities = []
        if self.bridge is not None:
            self._tx_counter = (self.bridge._tx_counter, self.bridge._hb_counter)
        if self._reader is not None:
            self._reader.join(timeout=1.0)
            self._reader = None
        for what, close in (('bus', getattr(self.bus, 'shutdown', None)), ('log', getattr(self._log, 'close', None))):
            try:
                if close is not None:
                    close()
            except Exception as exc:  # noqa: BLE001
                log.error(f'{reason}: closing the {what} failed: {exc}')
        self.bridge = self.bus = self._log = None

    def destroy_node(self) -> None:
        self.close_bus('exit')
        super().destroy_node()
        # rclpy's LifecycleNode leaves its state machine, which holds the rcl node, to the garbage collector, and
        # with it the context's DDS participant (Fast DDS 2.14 can deadlock destroying one at interpreter exit)
        machine = getattr(self, '_state_machine', None)
        if machine is not None:
            machine.destroy_when_not_in_use()

    # ------------------------------------------------------------------ the reader thread
    def _read_bus(self) -> None:
        """Frames off the bus: ours queued for the control tick, others counted and dropped (never blocks it)."""
        bus, ids, rx = self.bus, self._rx_ids, self._rx
        while not self._stop.is_set():
            try:
                frame = bus.recv(timeout=0.05)
            except Exception as exc:  # noqa: BLE001 - handed to the control tick, which faults the bridge
                rx.append(exc)
                self._stop.wait(0.05)  # back-off on a dead bus, not synchronisation
                continue
            if frame is None:
                continue
            if frame.arbitration_id in ids and frame.is_extended_id:
                if len(rx) == rx.maxlen:
                    self.rx_counts['dropped'] += 1
                rx.append((frame, time.time()))
            else:
                self.rx_counts['other_id'] += 1

    def _drain(self, now: float) -> None:
        for _ in range(min(_MAX_RX_PER_TICK, len(self._rx))):
            item = self._rx.popleft()
            if isinstance(item, Exception):
                self.bridge.receive_error(f'CAN receive failed: {type(item).__name__}: {item}', now)
                self.get_logger().error(f'CAN receive failed: {item}: FAULT', throttle_duration_sec=1.0)
                continue
            frame, wall = item
            decoded = self.bridge.on_frame(frame, now, wall)
            if isinstance(decoded, ValveFrame) and decoded.kind == 'rc':
                stamp = self._ros_now() if self.get_clock().ros_time_is_active else decoded.timestamp
                self._rc_pub.publish(valve_msg(decoded.values, stamp))

    # ------------------------------------------------------------------ callbacks
    def _on_cmd(self, msg: ValveCommand, info: dict) -> None:
        try:
            def publishers():
                infos = self.get_publishers_info_by_topic(self.params['command_topic'])
                return [bytes(i.endpoint_gid).hex() for i in infos]
            res = self.bridge.submit_published(valve_values(msg), from_time(msg.header.stamp), time.monotonic(),
                                               self._ros_now(), publishers, info.get('publication_sequence_number'))
            if res:
                self._deadline.reset()
            else:
                self.get_logger().warning(f'command refused: {res.reason}', throttle_duration_sec=1.0)
        except Exception as exc:  # noqa: BLE001 - a bad message never kills the node
            self.get_logger().error(f'command refused: {type(exc).__name__}: {exc}', throttle_duration_sec=1.0)

    def _on_deadline(self) -> None:
        self._deadline.cancel()
        self._on_control()

    def _on_control(self) -> None:
        try:
            now = time.monotonic()
            self._drain(now)
            if not self._active:
                return
            if self._auto_arm_pending and not self.bridge.safety.consent():
                self._auto_arm_pending = False
                self.get_logger().warning(f'auto_arm: {self.bridge.arm(now).reason}')
            step = self.bridge.step(now, self.bus)
            if step.error:
                self.get_logger().error(f'{step.error}: FAULT (neutral; ~/clear_fault)', throttle_duration_sec=1.0)
            if step.tick.watchdog_tripped:
                self.get_logger().warning(self.bridge.safety.detail)
        except Exception as exc:  # noqa: BLE001 - ValveBridge.step never raises; this is the last line
            self.get_logger().error(f'control tick failed: {exc}', throttle_duration_sec=1.0)

    def _on_status(self) -> None:
        try:
            now = time.monotonic()
            data = self.bridge.status(now)
            msg = bridge_status_msg(data, self._ros_now())
            if not self._active:
                msg.detail = f'inactive: {msg.detail}'
            self._status_pub.publish(msg)
            self._diag_pub.publish(bridge_diagnostics(data, msg, dict(self.rx_counts), self.get_fully_qualified_name()))
            if self._active:
                self.bridge.heartbeat(now, self.bus)
                if self.bridge.safety.source is not None:  # locked: a second publisher appearing is a fault
                    n = self.count_publishers(self.params['command_topic'])
                    if n > 1:
                        self.bridge.safety.foreign_source(f'{n} publishers on {self.params["command_topic"]}', now)
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f'status failed: {exc}', throttle_duration_sec=1.0)

    def _arm(self, now: float) -> EventResult:
        return self.bridge.arm(now) if self._active else EventResult(False, 'node not active: activate it first')

    def _estop(self, now: float) -> EventResult:
        res = self.bridge.estop(now)
        self.bridge.send_neutral(self.bus, now)  # at once, not at the next tick
        return res

    def _trigger(self, name: str, action):
        def callback(request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            try:
                res = action(time.monotonic())
                response.success, response.message = bool(res), res.reason
            except Exception as exc:  # noqa: BLE001
                response.success, response.message = False, f'{type(exc).__name__}: {exc}'
            if name == 'estop':
                self.get_logger().warning(f'~/estop: {response.message}')
            else:
                self.get_logger().info(f'~/{name}: {response.message}')
            return response
        return callback


def main(args=None) -> int:
    init(args)
    # a bad commissioning file: say which, exit 1; a signal while starting: no bus was opened, exit 0
    node, rc = start(CanBridge, rclpy.logging.get_logger('can_bridge'), STARTUP_ERRORS)
    if node is None:
        return rc
    rc = 0
    try:
        if not autostart(node):
            rc = 1
        else:
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - a signal during spin_once: see node_main.shutdown_race
        if not shutdown_race(exc):
            node.get_logger().error(f'spin failed: {exc}')
            rc = 1
    finally:
        node.close_bus('exit')  # the final neutral frame, also after SIGINT/SIGTERM
        node.destroy_node()
        try_shutdown()
    return rc


if __name__ == '__main__':
    raise SystemExit(main())
