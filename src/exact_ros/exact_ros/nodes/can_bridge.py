"""can_bridge: lifecycle node between ValveCommand topics and the excavator's CAN bus (a thin wrapper of exact.bridge).

Lifecycle: configure reads and checks the parameters, opens the bus (python-can), the optional bus log and a
``ValveBridge``, sends one neutral frame and starts receiving (RC frames -> ``rc_topic``) and ``~/status``;
activate starts the ValveCommand stream at ``control_rate_hz`` (neutral until armed) and allows arming (``auto_arm``
arms at once); deactivate disarms and sends neutral (the stream stops); cleanup/shutdown/error and the process exit
(also SIGINT/SIGTERM) send a last neutral frame and close bus and log. Inactive, nothing is sent but RC frames are
still republished and commands are refused (counted as ``not_armed``).

Time: ``now`` is the node clock, read in each callback; a command's header stamp is its ``stamp``, so publishers
must stamp with the same clock (ROS time). At receipt a command is refused if its stamp is older than
``max_stamp_age_s`` or more than ``max_future_s`` ahead; an accepted one drives the valves until
``watchdog_timeout_s`` after its receipt, so at most ``max_stamp_age_s + watchdog_timeout_s + 1/control_rate_hz``
after its stamp. A clock going backwards faults the bridge (neutral until ``~/clear_fault``).

Threads: the bus is polled without blocking in the control timer and every callback is in the node's default
mutually exclusive callback group, so one callback at a time touches the ``ValveBridge`` with any executor and no
thread of our own exists. RC frames are republished at most one control period after receipt, stamped with the
frame's receive time (python-can timestamp: kernel time on socketcan; the node clock under sim time).
"""

from __future__ import annotations

import can
import rclpy
import rclpy.logging
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from exact.bridge import EventResult, FrameLogger, SafetyConfig, ValveBridge, ValveFrame
from exact.bridge.canlog import LOG_SUFFIXES
from exact.config import from_dict
from exact_msgs.msg import BridgeStatus, ValveCommand
from exact_ros.convert import bridge_status_msg, from_time, valve_msg, valve_values
from exact_ros.node_main import shutdown_race

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
_D = SafetyConfig()
#: (name, default, description with units, read_only). Changes of the others apply at the next configure.
PARAMETERS: tuple[tuple[str, object, str, bool], ...] = (
    ('can_interface', 'virtual', 'python-can interface: virtual (tests, one process only) or socketcan', True),
    ('can_channel', 'can0', 'CAN channel: socketcan device, or any name on the virtual bus', True),
    ('dbc_file', '', "DBC file; '' = the repository's params/can/exact_excavator.dbc", True),
    ('control_rate_hz', 100.0, 'ValveCommand frame and safety tick rate (0, 1000] [Hz]', False),
    ('envelope_min', list(_D.envelope_min), 'lowest command swing, boom, stick, bucket, each <= 8190 [counts]', False),
    ('envelope_max', list(_D.envelope_max), 'highest command swing, boom, stick, bucket, each >= 8190 [counts]', False),
    ('slew_rate', list(_D.slew_rate),
     'growth limit of |command - 8190| per joint, none toward 8190 [counts/s]', False),
    ('watchdog_timeout_s', _D.watchdog_timeout_s, 'commands older than this since receipt -> neutral [s]', False),
    ('max_stamp_age_s', _D.max_stamp_age_s, 'commands whose header stamp is older at receipt are refused [s]', False),
    ('max_future_s', _D.max_future_s, 'commands stamped further ahead than this are refused [s]', False),
    ('log_file', '', "bus log: .log (candump), .blf or .asc; '' = off", False),
    ('status_rate_hz', 10.0, '~/status and BridgeHeartbeat frame rate (0, 100] [Hz]', False),
    ('auto_arm', False, 'arm on activate (demos and simulation only)', False),
    ('autostart', True, 'main(): configure and activate at start (false: leave it to a lifecycle manager)', True),
    ('command_topic', '/excavator/valve_cmd', 'ValveCommand input (reliable, depth 10)', True),
    ('rc_topic', '/rc/valve_cmd', 'decoded remote-control frames, ValveCommand output', True),
)
_MAX_RX_PER_TICK = 256  # frames read per control tick (a 1 Mbit/s bus carries < 100 per 10 ms)


def check_parameters(p: dict) -> SafetyConfig:
    """The SafetyConfig of parameter values ``p``; ValueError naming the parameter if one is wrong."""
    for name, hi in (('control_rate_hz', 1000.0), ('status_rate_hz', 100.0)):
        if not 0 < p[name] <= hi:
            raise ValueError(f'parameter {name}: {p[name]} must lie in (0, {hi}] [Hz]')
    if p['log_file'] and not p['log_file'].lower().endswith(LOG_SUFFIXES):
        raise ValueError(f"parameter log_file: {p['log_file']!r} must end in one of {LOG_SUFFIXES} or be ''")
    fields = ('envelope_min', 'envelope_max', 'slew_rate', 'watchdog_timeout_s', 'max_stamp_age_s', 'max_future_s')
    values = {k: list(p[k]) if k in fields[:3] else p[k] for k in fields}
    values['control_period_s'] = 1.0 / p['control_rate_hz']
    try:
        return from_dict(SafetyConfig, values, 'parameters')
    except ValueError as exc:
        if 'control_period_s' not in str(exc):
            raise
        raise ValueError(f'{exc} (control_period_s = 1 / control_rate_hz)') from exc


class CanBridge(LifecycleNode):
    """The lifecycle node; ``bridge`` (a ``ValveBridge``) and ``bus`` exist between configure and cleanup."""

    def __init__(self, **kwargs) -> None:
        super().__init__('can_bridge', **kwargs)
        for name, default, text, read_only in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text, read_only=read_only))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.bridge: ValveBridge | None = None
        self.bus: can.BusABC | None = None
        self._log: FrameLogger | None = None
        self._active = False
        self._entities: list = []  # (destroy function, entity) of what configure created

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _params(self) -> dict:
        return {name: self.get_parameter(name).value for name, *_ in PARAMETERS}

    def _on_set_parameters(self, params: list) -> SetParametersResult:
        try:
            check_parameters({**self._params(), **{q.name: q.value for q in params}})
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        p = self._params()
        what = ''  # the errors of check_parameters name the parameter
        try:
            config = check_parameters(p)
            what = f"log file {p['log_file']}: "
            self._log = FrameLogger(p['log_file']) if p['log_file'] else None
            what = f"DBC {p['dbc_file'] or '(default)'}: "
            self.bridge = ValveBridge(config, dbc_path=p['dbc_file'] or None, logger=self._log)
            what = f"bus {p['can_interface']}:{p['can_channel']}: "
            self.bus = can.Bus(interface=p['can_interface'], channel=p['can_channel'], receive_own_messages=False)
        except Exception as exc:  # any failure here fails the transition, with the reason
            self.get_logger().error(f'configure failed: {what}{exc}')
            self.close_bus('configure failed')
            return FAILURE
        self.bridge.send_neutral(self.bus, self._now())
        keep = self._entities.append
        self._status_pub = self.create_publisher(BridgeStatus, '~/status', 10)
        self._rc_pub = self.create_publisher(ValveCommand, p['rc_topic'], 10)
        keep((self.destroy_publisher, self._status_pub))
        keep((self.destroy_publisher, self._rc_pub))
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        keep((self.destroy_subscription, self.create_subscription(ValveCommand, p['command_topic'], self._on_cmd, qos)))
        for name, action in (('arm', self._arm), ('disarm', self.bridge.disarm), ('estop', self._estop),
                             ('reset_estop', self.bridge.reset_estop), ('clear_fault', self.bridge.clear_fault)):
            keep((self.destroy_service, self.create_service(Trigger, f'~/{name}', self._trigger(name, action))))
        keep((self.destroy_timer, self.create_timer(1.0 / p['control_rate_hz'], self._on_control)))
        keep((self.destroy_timer, self.create_timer(1.0 / p['status_rate_hz'], self._on_status)))
        self._auto_arm = bool(p['auto_arm'])
        self.get_logger().info(f"bus {p['can_interface']}:{p['can_channel']} open, DBC {self.bridge.codec.dbc_path}, "
                               f"log {p['log_file'] or 'off'}; neutral frame sent")
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = True
        if self._auto_arm:
            self.get_logger().warning(f'auto_arm: {self.bridge.arm(self._now()).reason}')
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self.bridge.send_neutral(self.bus, self._now())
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

    def close_bus(self, reason: str) -> None:
        """Send a last neutral frame, then close bus and log and remove topics/services/timers (idempotent)."""
        self._active = False
        if self.bridge is not None and self.bus is not None:
            sent = self.bridge.send_neutral(self.bus, self._now())
            # after SIGINT/SIGTERM the context is down: a logger without a rosout publisher
            log = self.get_logger() if self.context.ok() else rclpy.logging.get_logger(f'{self.get_name()}.exit')
            log.info(f"{reason}: final neutral frame {'sent' if sent else 'NOT sent'}, bus closed")
        for destroy, entity in self._entities:
            destroy(entity)
        self._entities = []
        if self.bus is not None:
            self.bus.shutdown()
        if self._log is not None:
            self._log.close()
        self.bridge = self.bus = self._log = None

    def destroy_node(self) -> None:
        self.close_bus('exit')
        super().destroy_node()

    # ------------------------------------------------------------------ callbacks
    def _on_cmd(self, msg: ValveCommand) -> None:
        res = self.bridge.submit(valve_values(msg), from_time(msg.header.stamp), self._now())
        if not res:
            self.get_logger().warning(f'command refused: {res.reason}', throttle_duration_sec=1.0)

    def _on_control(self) -> None:
        now = self._now()
        if self._active:
            step = self.bridge.step(now, self.bus)
            if step.error:
                self.get_logger().error(f'{step.error}: FAULT (neutral; ~/clear_fault)', throttle_duration_sec=1.0)
            if step.tick.watchdog_tripped:
                self.get_logger().warning(self.bridge.safety.detail)
        try:
            for _ in range(_MAX_RX_PER_TICK):
                if (frame := self.bus.recv(timeout=0.0)) is None:
                    break
                decoded = self.bridge.on_frame(frame)
                if isinstance(decoded, ValveFrame) and decoded.kind == 'rc':
                    stamp = now if self.get_clock().ros_time_is_active else decoded.timestamp
                    self._rc_pub.publish(valve_msg(decoded.values, stamp))
        except can.CanError as exc:
            self.get_logger().error(f'CAN receive failed: {exc}', throttle_duration_sec=1.0)

    def _on_status(self) -> None:
        now = self._now()
        msg = bridge_status_msg(self.bridge.status(now), now)
        if not self._active:
            msg.detail = f'inactive: {msg.detail}'
        self._status_pub.publish(msg)
        if self._active:
            self.bridge.heartbeat(now, self.bus)

    def _arm(self, now: float) -> EventResult:
        return self.bridge.arm(now) if self._active else EventResult(False, 'node not active: activate it first')

    def _estop(self, now: float) -> EventResult:
        res = self.bridge.estop(now)
        self.bridge.send_neutral(self.bus, now)  # at once, not at the next tick
        return res

    def _trigger(self, name: str, action):
        def callback(request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            res = action(self._now())
            response.success, response.message = bool(res), res.reason
            if name == 'estop':
                self.get_logger().warning(f'~/estop: {res.reason}')
            else:
                self.get_logger().info(f'~/{name}: {res.reason}')
            return response
        return callback


def main(args=None) -> int:
    rclpy.init(args=args)
    node = CanBridge()
    rc = 0
    try:
        if node.get_parameter('autostart').value and (node.trigger_configure() != SUCCESS
                                                      or node.trigger_activate() != SUCCESS):
            node.get_logger().error('autostart: configure/activate failed')
            rc = 1
        else:
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - a signal during spin_once: see node_main.shutdown_race
        if not shutdown_race(exc):
            raise
    finally:
        node.close_bus('exit')  # the final neutral frame, also after SIGINT/SIGTERM
        node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == '__main__':
    raise SystemExit(main())
