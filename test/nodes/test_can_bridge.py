"""can_bridge lifecycle node on real DDS (localhost) and a python-can virtual bus read by a test peer.

The node runs in this process (the virtual bus reaches only the same process) with a private context, its own
namespace and topics, driven by ``trigger_*()``; the peer bus sees every frame the node sends and injects RC
frames: a simulated remote control (``SimulatedRC``, enable held) gives the operator's consent. One test starts
the installed console scripts and ends them with SIGTERM.
"""

from __future__ import annotations

import gc
import os
import signal
import time
import uuid

import can
import numpy as np
import pytest
import yaml
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from exact.bridge import (
    STATE_ARMED,
    STATE_DISARMED,
    STATE_ESTOP,
    STATE_WATCHDOG_NEUTRAL,
    Heartbeat,
    SafetyConfig,
    ValveCodec,
    ValveFrame,
    read_log,
    validate_log,
)
from exact.bridge.limits import load_limits
from exact.bridge.rc import SimulatedRC
from exact.constants import NEUTRAL
from exact_msgs.msg import BridgeStatus, ValveCommand
from exact_ros.convert import valve_msg
from exact_ros.nodes.can_bridge import CanBridge, check_parameters
from rosutil import ROOT, RosContext, start_node

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
N4 = (NEUTRAL,) * 4
SERVICES = ('arm', 'disarm', 'estop', 'reset_estop', 'clear_fault')
TIMEOUT = 10.0  # [s] for any one wait (normally a fraction of a second)


class Rig:
    """A CanBridge node, a peer on its virtual bus and a test node with publisher, subscriptions and clients."""

    def __init__(self, cli_args: list[str] | None = None, rc: bool = True, **params) -> None:
        tag = uuid.uuid4().hex[:12]
        self.ns = f'/cbt{tag}'
        self.channel = f'can-bridge-{tag}-vbus'  # no trailing digits: BLF parses them as a channel number
        self.cmd_topic, self.rc_topic = f'{self.ns}/valve_cmd', f'{self.ns}/rc/valve_cmd'
        params = {'can_channel': self.channel, 'command_topic': self.cmd_topic, 'rc_topic': self.rc_topic, **params}
        self.ros = RosContext()
        self.peer = can.Bus(interface='virtual', channel=self.channel)  # before configure: sees the first frame
        self.node = CanBridge(context=self.ros.context, namespace=self.ns, cli_args=cli_args,
                              parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        self.ros.executor.add_node(self.node)
        self.ros.nodes.append(self.node)
        self.codec = ValveCodec()
        self.frames: list[ValveFrame] = []  # ValveCommand frames seen by the peer
        self.heartbeats: list[Heartbeat] = []
        self.test = self.ros.node('can_bridge_test', namespace=self.ns)
        self.pub = self.test.create_publisher(ValveCommand, self.cmd_topic, 10)
        self.status: list[BridgeStatus] = []
        self.rc: list[ValveCommand] = []
        self.test.create_subscription(BridgeStatus, f'{self.ns}/can_bridge/status', self.status.append, 10)
        self.test.create_subscription(ValveCommand, self.rc_topic, self.rc.append, 10)
        self.clients = {s: self.test.create_client(Trigger, f'{self.ns}/can_bridge/{s}') for s in SERVICES}
        self.target: tuple[int, ...] | None = None  # published every 20 ms while set
        self.sent: list[float] = []  # stamps of published commands [s]
        self.test.create_timer(0.02, self._publish_target)
        self.rc_sim = SimulatedRC(self.codec)  # the operator's remote control, enable released at first
        self.rc_running = rc
        self.test.create_timer(self.rc_sim.period_s, self._send_rc)

    def _send_rc(self) -> None:
        if self.rc_running:
            self.rc_sim.send(self.peer, time.time())

    def rejected(self, st: BridgeStatus) -> dict[str, int]:
        """Refused commands by reason, as the status message says (no snapshot of the live counters)."""
        return dict(zip(st.reject_reasons, st.reject_counts))

    def _publish_target(self) -> None:
        if self.target is not None:
            self.publish(self.target)

    def publish(self, values, stamp: float | None = None) -> None:
        stamp = self.test.get_clock().now().nanoseconds * 1e-9 if stamp is None else stamp
        msg = valve_msg([0] * 4, stamp)
        msg.swing, msg.boom, msg.stick, msg.bucket = values
        self.pub.publish(msg)
        self.sent.append(stamp)

    def drain(self) -> None:
        while (msg := self.peer.recv(timeout=0.0)) is not None:
            if self.codec.kind_of(msg.arbitration_id) is None:
                continue  # other traffic on the bus (a flood test)
            frame = self.codec.decode(msg)
            assert frame is not None, f'undecodable frame from the node: {self.codec.last_error}'
            (self.heartbeats if isinstance(frame, Heartbeat) else self.frames).append(frame)

    def spin_until(self, predicate, what: str, timeout: float = TIMEOUT) -> float:
        return self.ros.spin_until(lambda: (self.drain(), predicate())[1], timeout, what)

    def last(self) -> tuple[int, ...] | None:
        return self.frames[-1].values if self.frames else None

    def new_status(self, predicate=lambda s: True, what: str = 'a status') -> BridgeStatus:
        """The first status published after now that satisfies ``predicate``."""
        n = len(self.status)
        self.spin_until(lambda: any(predicate(s) for s in self.status[n:]), what)
        return next(s for s in self.status[n:] if predicate(s))

    def call(self, name: str) -> Trigger.Response:
        future = self.clients[name].call_async(Trigger.Request())
        self.spin_until(future.done, f'~/{name}')
        return future.result()

    def configure(self) -> None:
        assert self.node.trigger_configure() == SUCCESS
        self.spin_until(lambda: self.pub.get_subscription_count() > 0 and self.status
                        and self.node._rc_pub.get_subscription_count() > 0
                        and all(c.service_is_ready() for c in self.clients.values()), 'topics and services to match')

    def start(self, arm: bool = True) -> None:
        self.configure()
        assert self.node.trigger_activate() == SUCCESS
        if arm:
            self.press_enable()  # the operator's press arms the active bridge
            self.new_status(lambda s: s.state == STATE_ARMED, 'armed by the enable press')

    def press_enable(self) -> None:
        """Release the RC enable and press it again (each arming needs its own press)."""
        self.rc_sim.enable = False
        self.new_status(lambda s: s.rc_state == BridgeStatus.RC_FRESH and not s.rc_enable, 'the enable released')
        self.rc_sim.enable = True

    def drive_to(self, target: tuple[int, ...], expect: tuple[int, ...] | None = None) -> int:
        """Publish ``target`` until a frame carries ``expect`` (default: exactly the target).

        Returns the index of the first frame after the change.
        """
        expect = target if expect is None else expect
        self.drain()
        i0 = len(self.frames)
        self.target = target
        self.spin_until(lambda: self.last() == expect, f'a frame {expect}')
        return i0

    def close(self) -> None:
        self.ros.close()
        self.peer.shutdown()


def _values(frames) -> np.ndarray:
    return np.array([f.values for f in frames], dtype=np.int64).reshape(-1, 4)


def _valve_frames(path) -> list[ValveFrame]:
    codec = ValveCodec(check_counter=False)
    frames = [codec.decode(m) for m in read_log(path)]
    return [f for f in frames if isinstance(f, ValveFrame) and f.kind == 'valve']


def test_neutral_at_configure_stream_on_activate_and_commands_refused_until_armed(make_rig):
    r = make_rig()
    r.configure()
    r.new_status(what='status 1')
    st = r.new_status(what='status 2')  # >= 0.1 s inactive: nothing more than the configure frame
    assert [f.values for f in r.frames] == [N4]
    assert st.state == STATE_DISARMED and st.detail.startswith('inactive') and st.frames_sent == 1
    assert not r.call('arm').success  # arming needs the active state
    assert r.node.trigger_activate() == SUCCESS
    r.target = (NEUTRAL + 2000, NEUTRAL, NEUTRAL, NEUTRAL)  # while disarmed
    st = r.new_status(lambda s: s.commands_rejected >= 5, 'five refused commands')
    assert st.commands_rejected == st.commands_received and st.state == STATE_DISARMED
    assert r.rejected(st) == {'not_armed': st.commands_rejected}  # the same snapshot: no race with the counter
    r.spin_until(lambda: len(r.frames) >= 30, '30 frames')
    assert np.all(_values(r.frames) == NEUTRAL)
    counters = np.array([f.counter for f in r.frames])
    assert np.all(np.diff(counters) % 16 == 1)  # one rolling counter over every frame
    period = np.median(np.diff([f.timestamp for f in r.frames[1:]]))
    assert 0.005 < period < 0.02, period  # 100 Hz
    assert r.heartbeats and all(h.state == STATE_DISARMED for h in r.heartbeats)


def test_armed_command_ramps_to_exact_values_clamps_and_returns_at_once(make_rig):
    r = make_rig()
    r.start()
    target = (NEUTRAL + 3000, NEUTRAL - 1500, NEUTRAL, NEUTRAL + 500)
    i0 = r.drive_to(target)
    dev = np.abs(_values(r.frames[i0:]) - NEUTRAL)
    assert np.diff(dev, axis=0).max() <= 200  # 20000 counts/s * 10 ms per frame
    assert np.all(dev <= np.abs(np.array(target) - NEUTRAL))
    assert len(dev) >= 15  # 3000 counts take 15 frames
    i1 = r.drive_to((16380, 0, NEUTRAL, NEUTRAL), expect=(14190, 2190, NEUTRAL, NEUTRAL))  # envelope 8190 +- 6000
    r.spin_until(lambda: len(r.frames) > i1 + 60, 'frames at the clamped target')
    after = _values(r.frames[i1:])
    assert np.all(after[-20:] == (14190, 2190, NEUTRAL, NEUTRAL))
    assert np.all((after >= 2190) & (after <= 14190))
    assert set(after[:, 3]) <= {NEUTRAL + 500, NEUTRAL}  # toward neutral: one step, no ramp
    st = r.new_status()
    assert st.state == STATE_ARMED and st.commands_clamped >= 2 and st.commands_rejected == 0
    assert tuple(st.last_sent) == (14190, 2190, NEUTRAL, NEUTRAL)


def test_silence_gives_neutral_frames_within_200_ms(make_rig):
    r = make_rig(watchdog_timeout_s=0.15)
    r.start()
    r.drive_to((NEUTRAL + 600, NEUTRAL, NEUTRAL - 600, NEUTRAL))
    trips = r.new_status().watchdog_trips
    r.target = None  # silence from here
    t_last = r.sent[-1]
    r.spin_until(lambda: r.last() == N4, 'neutral frames')
    # the first neutral frame after the bridge received the last command (on the frames' wall clock): a publisher
    # starved for over 0.15 s before its last command has the watchdog fire (rightly) before that receipt
    received = time.time() - r.node.bridge.safety.last_command_age(time.monotonic())
    first = next(f for f in r.frames if f.timestamp > received and f.values == N4)
    last_moving = max(f.timestamp for f in r.frames if f.values != N4)
    delay = first.timestamp - t_last
    print(f'watchdog 0.15 s: first neutral frame {1e3 * delay:.1f} ms after the last command, '
          f'{1e3 * (first.timestamp - received):.1f} ms after its receipt, '
          f'{1e3 * (first.timestamp - last_moving):.1f} ms after the last moving frame')
    assert 0.15 - 0.005 <= first.timestamp - received and delay <= 0.2, (first.timestamp - received, delay)
    assert last_moving > t_last + 0.13  # the command was held (re-sent every cycle) until the watchdog
    st = r.new_status()
    assert st.state == STATE_WATCHDOG_NEUTRAL and st.watchdog_trips == trips + 1
    assert st.last_command_age > 0.15 and 'watchdog' in st.detail


def test_estop_is_latched_through_commands_and_arming_until_reset(make_rig):
    r = make_rig()
    r.start()
    r.drive_to((NEUTRAL + 400, NEUTRAL + 400, NEUTRAL, NEUTRAL))
    r.drain()
    i0 = len(r.frames)
    assert r.call('estop').success
    r.drain()
    i_resp = len(r.frames)  # the e-stop's own neutral frame was sent before the response
    assert not r.call('arm').success
    r.spin_until(lambda: len(r.frames) > i0 + 40, '40 frames after the e-stop')  # commands keep coming
    vals = _values(r.frames[i0:])
    k = i0 + int(np.argmax(np.all(vals == NEUTRAL, axis=1)))
    assert k < i_resp and np.all(_values(r.frames[k:]) == NEUTRAL)  # neutral at once, and it stays
    st = r.new_status(lambda s: r.rejected(s).get('estop', 0) >= 5, 'five commands refused by the e-stop')
    assert st.state == STATE_ESTOP
    reset = r.call('reset_estop')
    assert reset.success and 'disarmed' in reset.message
    assert r.new_status().state == STATE_DISARMED
    assert r.last() == N4
    refused = r.call('arm')  # the e-stop consumed the operator's press: a new one is needed
    assert not refused.success and 'press it again' in refused.message
    r.press_enable()  # the press arms on its own
    r.new_status(lambda s: s.state == STATE_ARMED, 'armed by the enable press')
    r.spin_until(lambda: r.last() not in (None, N4), 'moving frames after re-arming')


def test_deactivate_sends_neutral_and_stops_the_stream(make_rig):
    r = make_rig()
    r.start()
    r.drive_to((NEUTRAL, NEUTRAL + 800, NEUTRAL, NEUTRAL))
    assert r.node.trigger_deactivate() == SUCCESS
    r.drain()
    n, hb = len(r.frames), len(r.heartbeats)
    assert r.frames[-1].values == N4
    r.new_status()
    st = r.new_status()  # >= 0.1 s later: no frames at all while inactive
    r.drain()
    assert len(r.frames) == n and len(r.heartbeats) == hb
    assert st.state == STATE_DISARMED and st.detail.startswith('inactive') and tuple(st.last_sent) == N4
    assert not r.call('arm').success
    assert r.node.trigger_activate() == SUCCESS  # re-activation starts disarmed
    r.spin_until(lambda: len(r.frames) > n + 10, 'frames after re-activation')
    assert np.all(_values(r.frames[n:]) == NEUTRAL)
    assert r.node.trigger_deactivate() == SUCCESS and r.node.trigger_cleanup() == SUCCESS
    r.drain()
    assert r.frames[-1].values == N4 and r.node.bus is None


def test_rc_frames_from_the_bus_are_republished(make_rig):
    r = make_rig(rc=False)
    r.configure()  # inactive: RC frames are republished all the same
    values = [(NEUTRAL + 100 * k, NEUTRAL - 50 * k, 16380, 0) for k in range(5)]
    t0 = time.time()
    queue = list(enumerate(values))

    def send_next():  # an RC sends every 20 ms (frames closer than 10 ms are refused as a second sender)
        if queue:
            k, v = queue.pop(0)
            r.peer.send(r.codec.encode_rc(v, k))
    r.test.create_timer(0.02, send_next)
    r.spin_until(lambda: not queue, 'five RC frames sent')
    bad = r.codec.encode_rc((1, 2, 3, 4), 5)
    bad.data[0] ^= 0x01  # CRC no longer matches
    r.peer.send(bad)
    r.peer.send(can.Message(arbitration_id=0x123, data=b'\x00' * 8, is_extended_id=True))  # foreign traffic
    t1 = time.time()
    r.spin_until(lambda: len(r.rc) >= 5, 'five RC messages')
    st = r.new_status(lambda s: s.rc_frames_decoded >= 5, 'rc_frames_decoded')
    assert [(m.swing, m.boom, m.stick, m.bucket) for m in r.rc] == values
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in r.rc]
    assert all(t0 - 1e-3 <= s <= t1 + 1e-3 for s in stamps)  # the frames' receive time
    assert len(r.rc) == 5 and st.rc_frames_decoded == 5  # the corrupted frame is not republished
    assert sum(r.node.bridge.codec.rejected.values()) == 1  # the corrupted frame (checksum or too_early)
    assert r.node.rx_counts['other_id'] == 1  # counted and dropped by the reader thread, never decoded
    assert [f.values for f in r.frames] == [N4]  # RC frames never drive the valves


@pytest.mark.parametrize('suffix', ['log', 'blf'])
def test_bus_log_passes_offline_validation(make_rig, tmp_path, suffix):
    path = tmp_path / f'bus.{suffix}'
    r = make_rig(log_file=str(path), watchdog_timeout_s=0.1)
    r.start()
    r.drive_to((NEUTRAL + 1000, NEUTRAL - 1000, NEUTRAL + 300, NEUTRAL))
    r.target = None
    r.spin_until(lambda: r.last() == N4 and r.node.bridge.rc_frames_decoded >= 3, 'watchdog neutral')
    assert r.call('estop').success
    assert r.node.trigger_deactivate() == SUCCESS and r.node.trigger_cleanup() == SUCCESS  # closes the log
    r.drain()
    report = validate_log(path, SafetyConfig(watchdog_timeout_s=0.1))
    assert report.ok, report.violations[:5]
    assert report.valve_frames == len(r.frames) and report.heartbeat_frames >= 1
    assert report.rc_frames == report.rc_status_frames >= 3  # the RC's frames are in the log, in pairs
    logged = _valve_frames(path)
    assert logged[-1].values == N4 and max(abs(v - NEUTRAL) for f in logged for v in f.values) == 1000


def test_status_counts_sent_frames_and_refused_commands(make_rig):
    r = make_rig()
    r.start()
    now = r.test.get_clock().now().nanoseconds * 1e-9
    r.publish((NEUTRAL + 100,) * 4, now)
    r.publish((NEUTRAL + 100,) * 4, now)  # duplicate stamp
    r.publish((20000, NEUTRAL, NEUTRAL, NEUTRAL), now + 0.001)  # out of range (uint16 allows it)
    r.publish((NEUTRAL,) * 4, now - 1.0)  # stale stamp
    r.publish((NEUTRAL + 200,) * 4, now + 0.002)
    st = r.new_status(lambda s: s.commands_received == 5, 'five commands counted')
    assert st.commands_rejected == 3 and st.state == STATE_ARMED and 0 <= st.last_command_age < 0.2
    assert r.rejected(st) == {'duplicate_stamp': 1, 'out_of_range': 1, 'stale_stamp': 1}
    st = r.new_status(lambda s: s.state == STATE_WATCHDOG_NEUTRAL, 'the watchdog')
    assert st.last_command_age > 0.2 and tuple(st.last_sent) == N4
    assert r.node.trigger_deactivate() == SUCCESS
    st = r.new_status()
    r.drain()
    assert st.frames_sent == len(r.frames) and tuple(st.last_sent) == N4  # every frame counted, none lost
    assert st.watchdog_trips == 1 and st.state == STATE_DISARMED


def test_parameters_may_only_narrow_the_commissioned_limits_and_are_read_only(make_rig):
    r = make_rig(envelope_min=[1000, 2190, 2190, 2190])  # wider than the commissioned 2190
    assert r.node.trigger_configure() == FAILURE
    assert r.node.bus is None and r.peer.recv(timeout=0.0) is None
    res = r.node.set_parameters([Parameter('envelope_min', value=[2190] * 4),
                                 Parameter('watchdog_timeout_s', value=3600.0),
                                 Parameter('can_channel', value='can1')])
    assert not any(x.successful for x in res) and all('read-only' in x.reason for x in res)
    with pytest.raises(ValueError, match='envelope_min.swing: 1000 is wider than the commissioned limit 2190'):
        check_parameters(r.node.params, r.node.limits)
    for name, value, text in (('watchdog_timeout_s', 0.3, 'watchdog_timeout_s: 0.3 is wider'),
                              ('slew_rate', [3e4] * 4, 'slew_rate.swing'),
                              ('envelope_max', [14190, 14190, 15000, 14190], 'envelope_max.stick'),
                              ('max_future_s', 0.2, 'max_future_s'), ('control_rate_hz', 5000.0, 'control_rate_hz'),
                              ('log_file', 'bus.txt', 'log_file'), ('auto_arm', True, 'auto_arm')):
        p = {**r.node.params, 'envelope_min': [], name: value, 'can_interface': 'socketcan'}
        with pytest.raises(ValueError, match=text):
            check_parameters(p, r.node.limits)
    with pytest.raises(ValueError, match='control_period_s'):  # 4 Hz is slower than the 0.2 s watchdog
        check_parameters({**r.node.params, 'envelope_min': [], 'control_rate_hz': 4.0}, r.node.limits)
    narrow = check_parameters({**r.node.params, 'envelope_min': [4190] * 4, 'watchdog_timeout_s': 0.1},
                              r.node.limits)
    assert narrow.envelope_min == (4190,) * 4 and narrow.watchdog_timeout_s == 0.1 and narrow.require_consent


def test_params_file_lists_every_parameter_and_configures(make_rig):
    path = ROOT / 'params' / 'ros' / 'can_bridge.yaml'
    params = yaml.safe_load(path.read_text())['can_bridge']['ros__parameters']
    # its values are the declared defaults but can_interface (socketcan): test_params_files.py
    commissioned = SafetyConfig(require_consent=True)  # params/can/safety_limits.yaml = the core's defaults
    assert check_parameters(params, load_limits()) == commissioned
    r = make_rig(cli_args=['--ros-args', '--params-file', str(path)], can_interface='virtual')
    r.configure()
    assert r.node.get_parameter('can_interface').value == 'virtual'  # test override of socketcan
    assert r.node.bridge.config == commissioned


def test_sigterm_ends_the_node_process_with_a_final_neutral_frame(tmp_path):
    tag = uuid.uuid4().hex[:12]
    log = tmp_path / 'proc.log'
    # the simulated excavator's RC holds the enable on the same virtual bus: one process (container)
    proc = start_node('exact_ros', 'container', '-r', f'__ns:=/cbp{tag}', '-p', f'can_channel:=proc-{tag}-vbus',
                      '-p', 'auto_arm:=true', '-p', f'command_topic:=/cbp{tag}/valve_cmd', '-p', f'log_file:={log}',
                      '-p', 'rc_mode:=on_ready', '-p', 'command_source:=can', '-p', 'sensors:=none',
                      '-r', f'/excavator/joint_states:=/cbp{tag}/joint_states', '-r', f'/rc/valve_cmd:=/cbp{tag}/rc',
                      prefix=['--node', 'exact_ros.nodes.sim_excavator:SimExcavator',
                              '--node', 'exact_ros.nodes.can_bridge:CanBridge'])
    try:
        with RosContext() as ros:
            node = ros.node('sigterm_test')
            got: list[BridgeStatus] = []
            node.create_subscription(BridgeStatus, f'/cbp{tag}/can_bridge/status', got.append, 10)
            pub = node.create_publisher(ValveCommand, f'/cbp{tag}/valve_cmd', 10)
            clock = node.get_clock()
            node.create_timer(0.02, lambda: pub.publish(valve_msg([NEUTRAL + 500] * 4, clock.now().nanoseconds * 1e-9)))
            ros.spin_until(lambda: any(m.state == STATE_ARMED and m.last_sent[0] == NEUTRAL + 500 for m in got),
                           20, 'the process to follow a command')
            proc.send_signal(signal.SIGTERM)  # while commands still arrive
            out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, out
    assert 'autonomy enable pressed' in out and 'exit: final neutral frame sent' in out, out
    report = validate_log(log)
    assert report.ok and report.valve_frames >= 5, report.summary()  # neutral, 3-frame ramp, ..., neutral
    frames = _valve_frames(log)
    assert frames[0].values == N4 and frames[-1].values == N4
    assert any(f.values == (NEUTRAL + 500,) * 4 for f in frames)


def test_a_node_that_cannot_start_in_the_container_closes_the_bridge_built_before_it(tmp_path):
    tag = uuid.uuid4().hex[:12]
    log = tmp_path / 'proc.log'
    proc = start_node('exact_ros', 'container', '-r', f'__ns:=/cbs{tag}', '-p', f'can_channel:=proc-{tag}-vbus',
                      '-p', 'can_interface:=virtual', '-p', f'log_file:={log}', '-p', 'sensors:=none',
                      '-p', 'jpeg_quality:=0',  # the simulated excavator's: must lie in [1, 100]
                      prefix=['--node', 'exact_ros.nodes.can_bridge:CanBridge',
                              '--node', 'exact_ros.nodes.sim_excavator:SimExcavator'])
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 1, out
    assert 'SimExcavator: start failed: parameter jpeg_quality: 0 must lie in [1, 100]' in out, out
    assert 'Traceback' not in out, out
    assert 'exit: final neutral frame sent' in out, out  # the bridge, built first, closed by the container
    frames = _valve_frames(log)
    assert frames and all(f.values == N4 for f in frames)


def test_a_failed_configure_ends_the_autostarted_process_with_code_1():
    proc = start_node('exact_ros', 'can_bridge', '-r', f'__ns:=/cbf{uuid.uuid4().hex[:12]}',
                      '-p', 'dbc_file:=/nonexistent/excavator.dbc')
    out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 1, out
    assert 'configure failed: DBC /nonexistent/excavator.dbc' in out and 'DBC file not found' in out


def _native_threads() -> int:
    """Threads of this process, native ones included (a Fast DDS participant runs about eight)."""
    gc.collect()
    return len(os.listdir('/proc/self/task'))


def test_destroying_the_bridge_frees_its_dds_participant_at_once():
    # rclpy's LifecycleNode keeps the rcl node (and the context's participant) alive in its state machine until
    # the garbage collector takes the Python object; participants left so to interpreter exit can deadlock it
    warm = Rig()  # process-wide threads (logging, the first participant's shared ones) start once
    warm.close()
    before = _native_threads()
    r = Rig()
    r.configure()
    opened = _native_threads()
    r.close()  # r, its nodes and its context object stay referenced here
    closed = _native_threads()
    assert opened >= before + 4, (before, opened)  # the measure sees a participant
    assert closed <= before, f'{closed - before} threads left after destroy_node ({before} -> {opened} -> {closed})'
