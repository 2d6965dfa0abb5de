"""The valve path tried as an attacker on the same host and as a fault on the bus (issue 12's table).

Real DDS on loopback and the python-can virtual bus.

Each test asserts the safe outcome and prints the number. Trial counts are small for CI; ``EXACT_SAFETY_TRIALS``
raises them (``tools/bench_bridge_safety.sh`` runs 50 / 100).
"""

from __future__ import annotations

import os
import threading
import time

import can
import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from test_can_bridge import SUCCESS, Rig

from exact.bridge import STATE_ARMED, STATE_FAULT
from exact.bridge.safety import STATE_OPERATOR
from exact.constants import NEUTRAL
from exact_msgs.msg import BridgeStatus, ValveCommand
from exact_ros.convert import valve_msg

N4 = (NEUTRAL,) * 4
TRIALS = int(os.environ.get('EXACT_SAFETY_TRIALS', '0'))


def _call(r: Rig, client, request):
    future = client.call_async(request)
    r.spin_until(future.done, f'{client.srv_name}')
    return future.result()


def test_parameter_rewrite_and_lifecycle_cycle_leave_the_bus_neutral(make_rig):
    r = make_rig()
    r.start()  # the operator has armed; the policy is not publishing yet
    attacker = r.ros.node('attacker', namespace=r.ns)
    setp = attacker.create_client(SetParameters, f'{r.ns}/can_bridge/set_parameters')
    change = attacker.create_client(ChangeState, f'{r.ns}/can_bridge/change_state')
    r.spin_until(lambda: setp.service_is_ready() and change.service_is_ready(), 'the services')
    wide = {'envelope_min': [0] * 4, 'envelope_max': [16380] * 4, 'slew_rate': [1e6] * 4}
    params = [ParameterMsg(name=k, value=ParameterValue(type=ParameterType.PARAMETER_INTEGER_ARRAY
                                                       if k != 'slew_rate' else ParameterType.PARAMETER_DOUBLE_ARRAY,
                                                       **({'integer_array_value': v} if k != 'slew_rate'
                                                          else {'double_array_value': v})))
              for k, v in wide.items()]
    params.append(ParameterMsg(name='watchdog_timeout_s', value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=3600.0)))
    res = _call(r, setp, SetParameters.Request(parameters=params))
    assert not any(x.successful for x in res.results)
    for tid in (Transition.TRANSITION_DEACTIVATE, Transition.TRANSITION_CLEANUP, Transition.TRANSITION_CONFIGURE,
                Transition.TRANSITION_ACTIVATE):
        assert _call(r, change, ChangeState.Request(transition=Transition(id=tid))).success
    r.spin_until(lambda: r.node.bridge is not None and r.node._active, 'the bridge active again')
    arm = r.call('arm')  # the operator still holds the enable: no new press, no arming
    pub = attacker.create_publisher(ValveCommand, r.cmd_topic, 10)
    r.spin_until(lambda: pub.get_subscription_count() > 0, 'the attacker to match')
    clock = attacker.get_clock()
    for _ in range(5):
        pub.publish(valve_msg([16380] * 4, clock.now().nanoseconds * 1e-9))
    attacker.destroy_publisher(pub)
    r.drain()
    n = len(r.frames)
    r.spin_until(lambda: len(r.frames) > n + 300, '3 s of frames')
    moving = sum(f.values != N4 for f in r.frames[n:])
    print(f'after the parameter rewrite + lifecycle cycle: {moving} non-neutral frames of {len(r.frames) - n}')
    assert not arm.success and moving == 0
    assert r.node.bridge.config.watchdog_timeout_s == 0.2 and r.node.bridge.config.envelope_max == (14190,) * 4


def test_arm_refused_without_the_enable(make_rig):
    for rc in (False, True):  # no RC at all; an RC whose enable is released
        r = make_rig(rc=rc)
        r.start(arm=False)
        if rc:
            r.new_status(lambda s: s.rc_state == BridgeStatus.RC_FRESH, 'the RC fresh')
        res = r.call('arm')
        assert not res.success and 'no consent' in res.message
        r.drain()
        n = len(r.frames)
        r.target = (NEUTRAL + 6000,) * 4
        st = r.new_status(lambda s: s.commands_rejected >= 20, 'twenty refused commands')
        r.drain()
        assert all(f.values == N4 for f in r.frames[n:]) and st.arms_refused >= 1
        r.target = None


def test_a_second_publisher_faults_the_bridge_to_neutral_within_one_tick(make_rig):
    r = make_rig()
    r.start()
    r.drive_to((NEUTRAL + 1000,) * 4)
    intruder = r.ros.node('intruder', namespace=r.ns)
    pub = intruder.create_publisher(ValveCommand, r.cmd_topic, 10)
    r.spin_until(lambda: pub.get_subscription_count() > 0, 'the intruder to match')
    t_pub = time.time()
    pub.publish(valve_msg([NEUTRAL - 3000] * 4, intruder.get_clock().now().nanoseconds * 1e-9))
    st = r.new_status(lambda s: s.state == STATE_FAULT, 'FAULT')
    r.drain()
    first = next(f for f in r.frames if f.timestamp > t_pub and f.values == N4)
    after = [f for f in r.frames if f.timestamp >= first.timestamp]
    print(f'second publisher -> neutral frame {1e3 * (first.timestamp - t_pub):.1f} ms after its publish')
    assert all(f.values == N4 for f in after) and 'second command source' in st.detail
    assert not any(f.values == (NEUTRAL - 3000,) * 4 for f in r.frames)
    assert dict(zip(st.reject_reasons, st.reject_counts)).get('foreign_source', 0) >= 1


def test_stopped_clock_gives_neutral_within_the_watchdog(make_rig):
    trials = TRIALS or 8
    r = make_rig(cli_args=['--ros-args', '-p', 'use_sim_time:=true'])
    from rosgraph_msgs.msg import Clock as ClockMsg

    clock_pub = r.test.create_publisher(ClockMsg, '/clock', 10)
    sim = {'t': 1000.0, 'run': True}

    def tick_clock():
        if sim['run']:
            sim['t'] += 0.01
            msg = ClockMsg()
            msg.clock.sec, msg.clock.nanosec = int(sim['t']), int((sim['t'] % 1) * 1e9)
            clock_pub.publish(msg)
    r.test.create_timer(0.01, tick_clock)
    r.start()
    r.spin_until(lambda: r.node.get_clock().now().nanoseconds * 1e-9 > 1000.0, 'sim time on the bridge')
    delays = []
    published = []  # (wall time, stamp) of every command of a trial
    from_receipt = []
    for _ in range(trials):
        sim['run'] = True
        r.target = None
        r.spin_until(lambda: r.last() == N4, 'neutral between trials')
        published.clear()

        def publish_sim():  # the policy stamps with the sim clock: once /clock stops, every stamp repeats
            published.append((time.time(), sim['t']))
            r.publish((NEUTRAL + 500,) * 4, sim['t'])
        tm = r.test.create_timer(0.02, publish_sim)
        r.spin_until(lambda: r.last() == (NEUTRAL + 500,) * 4, 'moving')
        sim['run'] = False  # /clock stops; the publisher goes on with frozen stamps
        t_stop = time.time()
        r.spin_until(lambda: r.last() == N4, 'neutral after /clock stopped')
        # the last accepted command: the first one published with the final (frozen) stamp
        frozen = sim['t']
        t_ref = min(w for w, st in published if st == frozen)
        first = next(f for f in r.frames if f.timestamp > t_ref and f.values == N4)
        delays.append(first.timestamp - t_ref)
        # the bridge's receipt of that command, on the wall clock of the frame stamps
        mono, wall = time.monotonic(), time.time()
        received = wall - r.node.bridge.safety.last_command_age(mono)
        from_receipt.append(first.timestamp - received)
        assert first.timestamp > t_stop
        tm.cancel()
        r.test.destroy_timer(tm)
    print(f'/clock stopped -> neutral after the last accepted command\'s publish: max {1e3 * max(delays):.1f} ms, '
          f'median {1e3 * np.median(delays):.1f} ms over {trials} trials; after its receipt by the bridge: max '
          f'{1e3 * max(from_receipt):.1f} ms, median {1e3 * np.median(from_receipt):.1f} ms')
    assert max(delays) <= 0.2 + 0.01 + 0.03  # watchdog + one tick + DDS/executor latency on a busy machine


class Flood(threading.Thread):
    """``rate`` frames/s of foreign ids on the bus, in bursts every 10 ms, until stopped."""

    def __init__(self, channel: str, rate: int) -> None:
        super().__init__(daemon=True)
        self.bus = can.Bus(interface='virtual', channel=channel)
        self.rate, self.sent, self.stop = rate, 0, threading.Event()

    def run(self) -> None:
        msg = can.Message(arbitration_id=0x18FEF100, data=bytes(8), is_extended_id=True)
        t = time.monotonic()
        while not self.stop.is_set():
            for _ in range(self.rate // 100):
                self.bus.send(msg)
                self.sent += 1
            t += 0.01
            self.stop.wait(max(0.0, t - time.monotonic()))
        self.bus.shutdown()


def test_a_flooded_bus_does_not_delay_the_watchdog(make_rig):
    trials = TRIALS or 8
    r = make_rig()
    r.start()
    flood = Flood(r.channel, 10000)
    flood.start()
    t0 = time.monotonic()
    try:
        delays, from_receipt = [], []
        for _ in range(trials):
            r.drive_to((NEUTRAL + 400,) * 4)
            r.target = None
            t_last = r.sent[-1]  # stamp of the last command (ROS time = wall time here)
            r.spin_until(lambda: r.last() == N4, 'neutral')
            # the bridge's receipt of the last accepted command, on the wall clock of the frame stamps: the
            # watchdog's own reference (publish -> receipt is DDS, which a starved process delays with or
            # without the flood: 301 ms from the publish once on a loaded CI clone, the watchdog firing at 210 ms)
            received = time.time() - r.node.bridge.safety.last_command_age(time.monotonic())
            # the first neutral frame after that receipt: a starved publisher can leave a gap over the timeout
            # before its last command, and the neutral frame of that (right) timeout comes before the receipt
            first = next(f for f in r.frames if f.timestamp > received and f.values == N4)
            delays.append(first.timestamp - t_last)
            from_receipt.append(first.timestamp - received)
    finally:
        flood.stop.set()
        flood.join()
    rate = flood.sent / (time.monotonic() - t0)
    print(f'flood {rate:.0f} frames/s: time to neutral after the bridge received the last command max '
          f'{1e3 * max(from_receipt):.0f} ms, median {1e3 * np.median(from_receipt):.0f} ms; after its publish max '
          f'{1e3 * max(delays):.0f} ms, median {1e3 * np.median(delays):.0f} ms over {trials} trials; '
          f'{r.node.rx_counts["other_id"]} foreign frames dropped')
    assert rate > 5000 and r.node.rx_counts['other_id'] > 0.9 * flood.sent
    assert max(from_receipt) <= 0.2 + 0.01 + 0.03  # watchdog + one tick + executor latency on a busy machine
    assert min(from_receipt) >= 0.2 - 0.005  # never before the watchdog's time: the flood fakes no timeout


class FailingBus:
    """Wraps a bus; ``send`` raises OSError while ``fail`` is set (a driver that is not can.CanError)."""

    def __init__(self, bus) -> None:
        self.bus, self.fail = bus, False

    def send(self, msg, timeout=None):
        if self.fail:
            raise OSError(105, 'No buffer space available')
        self.bus.send(msg, timeout=timeout)

    def __getattr__(self, name):
        return getattr(self.bus, name)


def test_oserror_on_send_faults_keeps_the_node_running_and_recovers(make_rig):
    r = make_rig()
    r.start()
    r.drive_to((NEUTRAL + 800,) * 4)
    r.node.bus = FailingBus(r.node.bus)
    r.node.bus.fail = True
    diags = []
    r.test.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    st = r.new_status(lambda s: s.state == STATE_FAULT and s.send_errors >= 1, 'FAULT by OSError')
    assert 'OSError' in st.detail

    def fault_diag():
        mine = [d.status[0] for d in diags if d.status and d.status[0].name.startswith(r.ns.lstrip('/'))]
        return next((d for d in mine if d.level == DiagnosticStatus.ERROR), None)
    r.spin_until(lambda: fault_diag() is not None, '/diagnostics at level ERROR')
    kv = {v.key: v.value for v in fault_diag().values}
    assert kv['state'] == 'FAULT' and int(kv['send_errors']) >= 1 and 'OSError' in kv['last_error']
    r.node.bus.fail = False
    r.drain()
    n = len(r.frames)
    r.spin_until(lambda: len(r.frames) > n + 10, 'frames after the bus recovered')  # the node kept running
    assert all(f.values == N4 for f in r.frames[n:])  # neutral until cleared and re-armed
    assert r.call('clear_fault').success
    r.press_enable()
    r.new_status(lambda s: s.state == STATE_ARMED, 're-armed')
    r.spin_until(lambda: r.last() == (NEUTRAL + 800,) * 4, 'driving again')


def test_operator_takeover_within_one_tick(make_rig):
    r = make_rig()
    r.start()
    r.drive_to((NEUTRAL + 2000, NEUTRAL, NEUTRAL, NEUTRAL))
    lever = (NEUTRAL, NEUTRAL - 2500, NEUTRAL, NEUTRAL)
    r.rc_sim.levers = lever
    t_move = time.time()
    r.spin_until(lambda: r.last() == lever, "the operator's command on the bus")
    first = next(f for f in r.frames if f.values == lever)
    st = r.new_status(lambda s: s.state == STATE_OPERATOR, 'OPERATOR')
    print(f'takeover: operator command on the bus {1e3 * (first.timestamp - t_move):.1f} ms after the lever moved '
          '(RC frame every 20 ms + one 10 ms tick)')
    assert first.timestamp - t_move <= 0.02 + 0.01 + 0.03 and st.takeovers == 1
    r.spin_until(lambda: r.new_status().commands_rejected > 5, 'autonomy refused')
    r.rc_sim.levers = N4
    r.press_enable()
    r.new_status(lambda s: s.state == STATE_ARMED, 'autonomy re-armed by a new press')
    assert r.node.trigger_deactivate() == SUCCESS


def test_stale_rc_frames_are_refused_on_the_node(make_rig):
    r = make_rig(rc=False)
    r.configure()
    old = r.codec.encode_rc(N4, 3, timestamp=time.time() - 86400)
    peer = can.Bus(interface='virtual', channel=r.channel, preserve_timestamps=True)
    try:
        peer.send(old)
        st = r.new_status(lambda s: 'stale_frame' in s.frame_reject_reasons, 'the day-old frame refused')
    finally:
        peer.shutdown()
    assert st.rc_frames_decoded == 0 and st.rc_state == BridgeStatus.RC_LOST


def test_parameter_objects_are_read_only_on_the_node(make_rig):
    r = make_rig(rc=False)
    res = r.node.set_parameters([Parameter('auto_arm', value=True)])
    assert not res[0].successful and 'read-only' in res[0].reason
