"""Operator consent, takeover, one command source, two clocks, RC frame checks and bus exceptions (pure logic + codec).

Everything here runs without ROS: ``SafetyStateMachine`` / ``ValveBridge`` with synthetic time, frames through the
real codec, and fake buses that raise. The node-level versions (real DDS, virtual bus) are in
test/nodes/test_bridge_attacks.py.
"""

from __future__ import annotations

import math

import can
import numpy as np
import pytest

from exact.bridge import (
    STATE_ARMED,
    STATE_DISARMED,
    STATE_ESTOP,
    STATE_FAULT,
    SafetyConfig,
    SafetyStateMachine,
    ValveBridge,
    ValveCodec,
)
from exact.bridge.limits import HARD_MAXIMA, SafetyLimits, load_limits, narrow
from exact.bridge.rc import RC_FRESH, RC_LOST, RcMonitor, SimulatedRC
from exact.bridge.safety import STATE_OPERATOR, OperatorInput
from exact.config import ConfigError
from exact.constants import NEUTRAL

N4 = (NEUTRAL,) * 4
HELD = OperatorInput(N4, enable=True)
RELEASED = OperatorInput(N4, enable=False)


def consent_sm(**kw) -> SafetyStateMachine:
    sm = SafetyStateMachine(SafetyConfig(require_consent=True, **kw))
    sm.arm_on_enable = True
    return sm


# ---------------------------------------------------------------------------------------------- consent
def test_arm_needs_a_fresh_held_enable_and_each_arming_its_own_press():
    sm = consent_sm()
    r = sm.arm(-0.02)
    assert not r and 'remote control lost' in r.reason and sm.counters.arms_refused == 1
    sm.observe_operator(HELD, -0.01)  # held since before the start: not a press
    assert sm.state == STATE_DISARMED and 'press it again' in sm.consent()
    sm.observe_operator(RELEASED, 0.01)
    assert not sm.arm(0.02) and 'not held' in sm.arm(0.02).reason
    assert sm.observe_operator(HELD, 0.03) == 'armed' and sm.state == STATE_ARMED  # the press arms
    assert sm.observe_operator(RELEASED, 0.04) == 'consent_lost' and sm.state == STATE_DISARMED
    assert sm.counters.consent_losses == 1
    sm.observe_operator(HELD, 0.05)
    assert sm.state == STATE_ARMED
    sm.observe_operator(None, 0.06)  # RC lost = released
    assert sm.state == STATE_DISARMED and sm.counters.consent_losses == 2
    sm.observe_operator(HELD, 0.07)  # RC back with the enable held: no press seen, no arming
    assert sm.state == STATE_DISARMED
    sm.observe_operator(RELEASED, 0.071)
    sm.observe_operator(HELD, 0.072)
    assert sm.state == STATE_ARMED
    sm.disarm(0.08)  # disarmed while held: the press is consumed
    r = sm.arm(0.09)
    assert not r and 'press it again' in r.reason
    sm.observe_operator(HELD, 0.1)
    assert sm.state == STATE_DISARMED  # held all along: no new press
    sm.observe_operator(RELEASED, 0.11)
    sm.observe_operator(HELD, 0.12)
    assert sm.state == STATE_ARMED


def test_no_arming_while_inactive_and_none_with_a_deflected_lever():
    sm = consent_sm()
    sm.arm_on_enable = False  # the node before activate
    sm.observe_operator(RELEASED, 0.0)
    sm.observe_operator(HELD, 0.01)
    assert sm.state == STATE_DISARMED
    sm.arm_on_enable = True
    assert sm.arm(0.02)  # ~/arm (or auto_arm) while the enable is held and unused
    sm.disarm(0.03)
    sm.observe_operator(RELEASED, 0.04)
    pushed = OperatorInput((NEUTRAL + 2000, NEUTRAL, NEUTRAL, NEUTRAL), enable=True)
    sm.observe_operator(pushed, 0.05)
    assert sm.state != STATE_ARMED and 'deflected' in sm.consent()


def test_takeover_puts_the_operators_command_on_the_bus_in_the_same_tick():
    sm = consent_sm(takeover_threshold=1000)
    sm.observe_operator(RELEASED, 0.0)
    sm.observe_operator(HELD, 0.01)
    t = 0.02
    for _ in range(30):
        assert sm.submit((NEUTRAL + 3000,) * 4, t, t)
        sm.observe_operator(HELD, t)
        sm.tick(t)
        t += 0.01
    assert sm.output == (NEUTRAL + 3000,) * 4
    lever = (NEUTRAL - 1001, NEUTRAL, NEUTRAL + 500, 16380)  # one lever 1001 counts out: past the threshold
    assert sm.observe_operator(OperatorInput(lever, enable=True), t) == 'takeover'
    out = sm.tick(t)
    assert sm.state == STATE_OPERATOR and out.state == STATE_OPERATOR
    assert tuple(out.output) == (NEUTRAL - 1001, NEUTRAL, NEUTRAL + 500, NEUTRAL + 6000)  # clamped, not slewed
    assert sm.counters.takeovers == 1
    assert not sm.submit((NEUTRAL + 3000,) * 4, t + 0.005, t + 0.005)  # autonomy refused from now on
    r = sm.arm(t + 0.01)
    assert not r and 'press it again' in r.reason
    sm.observe_operator(OperatorInput(N4, enable=False), t + 0.02)  # release ...
    sm.observe_operator(HELD, t + 0.03)  # ... and press: autonomy again
    assert sm.state == STATE_ARMED and tuple(sm.tick(t + 0.03).output) == N4


def test_threshold_boundary_and_forwarding_while_disarmed():
    sm = consent_sm(takeover_threshold=1000)
    sm.observe_operator(RELEASED, 0.0)
    sm.observe_operator(HELD, 0.01)
    at = OperatorInput((NEUTRAL + 1000, NEUTRAL - 1000, NEUTRAL, NEUTRAL), enable=True)
    assert sm.observe_operator(at, 0.02) == ''  # exactly at the threshold: no takeover
    assert sm.state == STATE_ARMED and tuple(sm.tick(0.02).output) == N4  # armed without command: neutral
    sm.observe_operator(OperatorInput(at.values, enable=False), 0.03)
    out = sm.tick(0.03)
    assert sm.state == STATE_DISARMED and tuple(out.output) == at.values  # manual driving through the bridge
    sm.observe_operator(None, 0.04)
    out = sm.tick(0.04)
    assert tuple(out.output) == N4 and out.neutral_reason == 'rc_lost'


def test_rc_estop_latches_and_outranks_everything():
    sm = consent_sm()
    sm.observe_operator(RELEASED, 0.0)
    sm.observe_operator(HELD, 0.01)
    assert sm.observe_operator(OperatorInput(N4, True, estop=True), 0.02) == 'estop'
    assert sm.state == STATE_ESTOP and tuple(sm.tick(0.02).output) == N4
    sm.reset_estop(0.03)
    sm.observe_operator(OperatorInput(N4, True, estop=True), 0.04)  # still pressed: latched again
    assert sm.state == STATE_ESTOP and sm.counters.estops == 2


# ---------------------------------------------------------------------------------------------- one source
def test_a_second_source_is_refused_and_faults_to_neutral():
    sm = SafetyStateMachine()
    sm.arm(0.0)
    assert sm.submit((NEUTRAL + 500,) * 4, 0.01, 0.01, source='policy')
    assert sm.source == 'policy'
    sm.tick(0.01)
    r = sm.submit((NEUTRAL - 3000,) * 4, 0.02, 0.02, source='intruder')
    assert not r and r.reason == 'foreign_source' and sm.state == STATE_FAULT
    assert tuple(sm.tick(0.02).output) == N4  # neutral in the same tick
    assert sm.counters.rejected_by_reason['foreign_source'] == 1 and sm.counters.faults == 1
    sm.clear_fault(0.03)
    sm.arm(0.04)
    assert sm.source is None  # a new arming locks afresh
    assert sm.submit((NEUTRAL,) * 4, 0.05, 0.05, source='intruder') and sm.source == 'intruder'


def test_future_stamps_of_one_source_cannot_starve_another():
    sm = SafetyStateMachine()
    sm.arm(0.0)
    assert sm.submit(N4, 0.049, 0.0, source='a')  # 49 ms ahead: inside max_future_s
    r = sm.submit(N4, 0.01, 0.01, source='b')  # the real one: faults the bridge instead of being locked out
    assert r.reason == 'foreign_source' and sm.state == STATE_FAULT


def test_command_sources_from_graph_and_sequence_numbers():
    from exact.bridge.core import CommandSources

    s = CommandSources()
    assert s.identify([], 1) == (None, '')
    assert s.identify(['aa'], 1) == ('aa', '') and s.identify(['aa'], 2) == ('aa', '')
    assert 'second writer' in s.identify(['aa'], 2)[1]  # a sequence number that does not increase
    assert s.identify(['aa', 'bb'], 9)[1].startswith('2 publishers')
    assert s.identify(['bb'], 1) == ('bb', '')  # a new publisher starts its own sequence


def test_two_publishers_at_arming_fault_instead_of_locking():
    bridge = ValveBridge()
    bridge.arm(0.0)
    r = bridge.submit_published(N4, 0.0, 0.0, 0.0, lambda: ['aa', 'bb'], 1)
    assert r.reason == 'foreign_source' and bridge.safety.state == STATE_FAULT
    bridge.clear_fault(0.01)
    bridge.arm(0.02)
    assert bridge.submit_published(N4, 0.02, 0.02, 0.02, lambda: ['aa'], 5) and bridge.safety.source == 'aa'
    assert bridge.submit_published(N4, 0.03, 0.03, 0.03, lambda: ['aa'], 6)
    r = bridge.submit_published(N4, 0.04, 0.04, 0.04, lambda: ['aa'], 2)  # a writer the graph does not show yet
    assert r.reason == 'foreign_source' and bridge.safety.state == STATE_FAULT
    bridge.clear_fault(0.05)  # disarmed: who publishes is not asked (no graph query)
    calls = []
    assert bridge.submit_published(N4, 0.06, 0.06, 0.06, lambda: calls.append(1) or [], 1).reason == 'not_armed'
    assert calls == []


# ---------------------------------------------------------------------------------------------- two clocks
def test_watchdog_runs_on_the_steady_clock_whatever_the_stamp_clock_does():
    sm = SafetyStateMachine(SafetyConfig(watchdog_timeout_s=0.2))
    sm.arm(100.0)
    sim = 5.0  # the ROS (sim) clock: stops at 5.0
    assert sm.submit((NEUTRAL + 400,) * 4, sim, 100.0, stamp_now=sim)
    steady = 100.0
    outs = []
    while steady < 100.5:
        steady += 0.01
        sm.submit((NEUTRAL + 400,) * 4, sim, steady, stamp_now=sim)  # frozen stamps: duplicates
        outs.append((steady, tuple(sm.tick(steady).output)))
    first_neutral = next(t for t, o in outs if o == N4)
    assert first_neutral - 100.0 <= 0.2 + 0.01 + 1e-9
    assert sm.counters.rejected_by_reason['duplicate_stamp'] > 10
    # a stamp judged against the stamp clock, not the steady one
    sm2 = SafetyStateMachine()
    sm2.arm(100.0)
    assert sm2.submit(N4, 5.0, 100.0, stamp_now=5.01)
    assert sm2.submit(N4, 5.02, 100.01, stamp_now=4.0).reason == 'future_stamp'
    assert sm2.submit(N4, 5.03, 100.02, stamp_now=math.nan).reason == 'bad_stamp'


# ---------------------------------------------------------------------------------------------- limits
def test_commissioning_file_is_checked_against_compiled_maxima(tmp_path):
    lim = load_limits()
    assert lim.watchdog_timeout_s <= HARD_MAXIMA['watchdog_timeout_s']
    base = {f: getattr(lim, f) for f in ('envelope_min', 'envelope_max', 'slew_rate', 'watchdog_timeout_s',
                                         'max_stamp_age_s', 'max_future_s', 'rc_timeout_s', 'takeover_threshold')}
    for key, bad, text in (('watchdog_timeout_s', 3600.0, 'compiled-in maximum'),
                           ('envelope_max', [14190, 16381, 14190, 14190], 'envelope_max.boom'),
                           ('envelope_min', [2190, 2190, -1, 2190], 'envelope_min.stick'),
                           ('slew_rate', [1e9] * 4, 'slew_rate.swing'), ('rc_timeout_s', 1.0, 'rc_timeout_s'),
                           ('takeover_threshold', 5, 'takeover_threshold')):
        with pytest.raises(ConfigError, match=text):
            SafetyLimits(**{**base, key: bad}, source='x.yaml')
    path = tmp_path / 'limits.yaml'
    path.write_text('watchdog_timeout_s: 0.1\n')
    with pytest.raises(ConfigError, match='missing key'):
        load_limits(path)
    path.write_text('\n'.join(f'{k}: {v}' for k, v in {**base, 'auto_arm': True}.items()))
    with pytest.raises(ConfigError, match="unknown key.*auto_arm"):
        load_limits(path)
    cfg = narrow(lim, {'watchdog_timeout_s': 0.1, 'envelope_max': [9000] * 4}, 0.01)
    assert cfg.watchdog_timeout_s == 0.1 and cfg.envelope_max == (9000,) * 4 and cfg.require_consent
    with pytest.raises(ValueError, match='wider'):
        narrow(lim, {'takeover_threshold': 5000}, 0.01)


# ---------------------------------------------------------------------------------------------- RC frames
def _rc_bridge(**kw) -> tuple[ValveBridge, ValveCodec, SimulatedRC]:
    bridge = ValveBridge(SafetyConfig(require_consent=True, **kw))
    bridge.safety.arm_on_enable = True
    tx = ValveCodec()
    rc = SimulatedRC(tx)
    return bridge, tx, rc


def test_rc_counter_must_advance_and_old_frames_are_refused():
    bridge, tx, rc = _rc_bridge()
    for f in rc.frames(999.98):  # released first: then the press arms
        bridge.on_frame(f, -0.02, 999.98)
    rc.enable = True
    recorded = []
    wall = 1000.0
    for k in range(16):  # one counter cycle, recorded
        frames = rc.frames(wall + 0.02 * k)
        recorded += frames
        for f in frames:
            assert bridge.on_frame(f, 0.02 * k, wall + 0.02 * k) is not None
    assert bridge.rc.state(0.3).state == RC_FRESH and bridge.safety.state == STATE_ARMED
    rejected = bridge.codec.rejected
    # the recorded cycle replayed with fresh bus timestamps, 5 ms after each frame of the live RC
    now, accepted, live_ok = 0.32, 0, 0
    for k in range(16):
        t = wall + now + 0.02 * k
        for f in rc.frames(t):  # the live RC goes on
            live_ok += bridge.on_frame(f, now + 0.02 * k, t) is not None
        for f in recorded[2 * k:2 * k + 2]:
            f2 = can.Message(arbitration_id=f.arbitration_id, data=f.data, is_extended_id=True, timestamp=t + 0.005)
            accepted += bridge.on_frame(f2, now + 0.02 * k + 0.005, t + 0.005) is not None
    print(f'replayed cycle beside the live RC: {accepted} of 32 replayed frames accepted, live {live_ok} of 32')
    assert accepted == 0 and live_ok == 32 and rejected['too_early'] == 32
    # the same replay once the live RC has gone silent: a 4-bit counter cannot tell (docs/safety.md: SecOC)
    # a day-old frame (its original timestamp), and one stamped in the future
    wall, now = wall + 1.0, 1.0
    old = rc.frames(wall - 86400.0)
    assert bridge.on_frame(old[0], now, wall) is None and rejected['stale_frame'] == 1
    fut = rc.frames(wall + 5.0)
    assert bridge.on_frame(fut[1], now, wall) is None and rejected['stale_frame'] == 2
    # a gap is counted, the frame accepted; a repeat and a step back are refused
    rc._counter = (rc._counter + 3) % 16
    gap = rc.frames(wall)
    skips = bridge.codec.counter_skips['rc']
    assert bridge.on_frame(gap[0], now, wall) is not None and bridge.codec.counter_skips['rc'] == skips + 1
    rep = can.Message(arbitration_id=gap[0].arbitration_id, data=gap[0].data, is_extended_id=True,
                      timestamp=wall + 0.02)
    assert bridge.on_frame(rep, now + 0.02, wall + 0.02) is None and bridge.codec.last_reason == 'counter_repeat'
    rc._counter = (rc._counter - 3) % 16
    back = rc.frames(wall + 0.04)
    assert bridge.on_frame(back[0], now + 0.04, wall + 0.04) is None
    assert bridge.codec.last_reason == 'counter_backwards'


def test_random_payloads_rarely_pass_and_never_pass_as_consent():
    bridge, tx, _ = _rc_bridge()
    rng = np.random.default_rng(7)
    passed = {'rc': 0, 'rc_status': 0}
    n = 20000
    for i in range(n):
        lay = tx.rc if i % 2 else tx.rc_status
        msg = can.Message(arbitration_id=lay.frame_id, is_extended_id=True, timestamp=0.02 * i,
                          data=bytes(rng.integers(0, 256, 8, dtype=np.uint8)))
        f = bridge.on_frame(msg, None, None)
        if f is not None:
            passed[f.kind] += 1
    rate = passed['rc'] / (n / 2)
    print(f'random payloads accepted: RcCommand {rate:.2%}, RcStatus {passed["rc_status"]} of {n // 2}')
    assert rate < 0.04  # CRC-4 (1/16) x counter advancing (7/16): ~2.7 %
    assert passed['rc_status'] == 0  # 52 reserved bits must be zero


def test_monitor_needs_both_frames_fresh():
    mon = RcMonitor(0.2)
    codec = ValveCodec()
    lever = codec.decode(codec.encode_rc(N4, 0))
    status = codec.decode(codec.encode_rc_status(True, 0))
    mon.on_frame(lever, 0.0)
    assert mon.view(0.0) is None and mon.state(0.0).age_s == -1
    mon.on_frame(status, 0.1)
    assert mon.view(0.2) == OperatorInput(N4, True) and mon.state(0.2).state == RC_FRESH
    assert mon.view(0.2001) is None and mon.state(0.25).state == RC_LOST  # the lever frame is 0.2 s old


# ---------------------------------------------------------------------------------------------- bus exceptions
class RaisingBus:
    """A bus whose send raises ``exc`` (after ``ok`` good sends); records what it was given."""

    def __init__(self, exc: BaseException, ok: int = 0) -> None:
        self.exc, self.ok, self.sent = exc, ok, []

    def send(self, msg, timeout=None):
        if self.ok <= 0:
            raise self.exc
        self.ok -= 1
        self.sent.append(msg)


@pytest.mark.parametrize('exc', [OSError(105, 'No buffer space available'), can.CanError('bus off'),
                                 RuntimeError('driver bug'), ValueError('bad frame')])
def test_every_send_exception_faults_to_neutral_and_never_escapes(exc):
    bridge = ValveBridge()
    bridge.arm(0.0)
    bus = RaisingBus(exc, ok=5)
    for k in range(5):
        bridge.submit((NEUTRAL + 2000,) * 4, 0.01 * k, 0.01 * k)
        assert bridge.step(0.01 * k, bus).sent
    step = bridge.step(0.05, bus)  # raises inside: caught
    assert not step.sent and type(exc).__name__ in step.error and bridge.safety.state == STATE_FAULT
    assert tuple(bridge.step(0.06, None).tick.output) == N4  # neutral from the next cycle
    bridge.heartbeat(0.07, bus)  # raises inside: caught
    assert bridge.send_errors == 2 and not bridge.send_neutral(bus, 0.08)
    assert bridge.status(0.08).send_errors == 3 and type(exc).__name__ in bridge.last_error


def test_an_error_inside_the_logic_sends_neutral_at_once():
    bridge = ValveBridge()
    bridge.arm(0.0)
    bridge.submit((NEUTRAL + 2000,) * 4, 0.0, 0.0)
    good = RaisingBus(RuntimeError(), ok=100)
    bridge.step(0.0, good)

    def broken(now):
        raise ZeroDivisionError('bug')

    bridge.safety.tick = broken
    step = bridge.step(0.01, good)
    assert step.sent and tuple(bridge.codec.decode(good.sent[-1]).values) == N4
    assert bridge.safety.state == STATE_FAULT and 'ZeroDivisionError' in step.error


class WeirdFrame:
    """Not a can.Message: what a broken driver might hand over."""

    is_extended_id = True
    arbitration_id = 0x0CFF1181
    timestamp = 'yesterday'
    data = None


def test_a_frame_that_breaks_the_decoder_faults_instead_of_raising():
    bridge = ValveBridge()
    assert bridge.on_frame(WeirdFrame(), 0.0, 1.0) is None
    assert bridge.receive_errors == 1 and bridge.safety.state == STATE_FAULT


# ---------------------------------------------------------------------------------------------- property
def test_property_wrapper_codec_raising_bus_and_time_going_backwards():
    """Random operations on ValveBridge + codec + a bus that sometimes raises, with time that sometimes goes back.

    Invariants: no exception escapes; every frame handed to the bus decodes to values inside the envelope; after
    any exception or backwards time the bridge is not ARMED until re-armed; a command older than the watchdog never
    reaches the bus.
    """
    rng = np.random.default_rng(12)
    cfg = SafetyConfig(require_consent=True)
    lo, hi = np.array(cfg.envelope_min), np.array(cfg.envelope_max)
    rx = ValveCodec(check_counter=False)
    for _episode in range(40):
        bridge = ValveBridge(cfg)
        bridge.safety.arm_on_enable = True
        rc = SimulatedRC(ValveCodec())
        bus = RaisingBus(OSError('flaky'), ok=10**9)
        now, wall, last_accept = 0.0, 1000.0, -1.0
        for _ in range(300):
            op = rng.integers(0, 10)
            dt = rng.choice([0.0, 0.005, 0.01, 0.05, 0.3, -0.02], p=[0.05, 0.3, 0.4, 0.15, 0.05, 0.05])
            now += dt
            wall += max(dt, 0.0)
            if op <= 2:
                rc.enable = bool(rng.random() < 0.8)
                rc.levers = tuple(int(v) for v in (NEUTRAL + rng.integers(-1500, 1500, 4) * (rng.random() < 0.2)))
                for f in rc.frames(wall):
                    bridge.on_frame(f, now, wall)
            elif op <= 5:
                vals = [int(v) for v in rng.integers(-100, 16500, 4)] if rng.random() < 0.9 else [math.nan] * 4
                if bridge.submit(vals, now + rng.normal(0, 0.05), now):
                    last_accept = now
            elif op == 6:
                bus.ok = int(rng.integers(0, 3))  # the next sends fail
            elif op == 7:
                bridge.arm(now)
            elif op == 8:
                bridge.clear_fault(now)
            n_before = len(bus.sent)
            step = bridge.step(now, bus)
            if step.error:
                assert bridge.safety.state == STATE_FAULT
            for msg in bus.sent[n_before:]:
                v = np.array(rx.decode(msg).values)
                assert np.all((v >= lo) & (v <= hi)), v
                if bridge.safety.state == STATE_ARMED and np.any(v != NEUTRAL) and last_accept >= 0 and \
                        bridge.safety.operator is not None and bridge.safety.operator.enable:
                    assert now - last_accept <= cfg.watchdog_timeout_s + 1e-9
            bus.ok = 10**9 if bus.ok <= 0 else bus.ok
