"""ValveBridge end to end on python-can virtual buses, bus logs and their offline validation."""

from __future__ import annotations

import math
import uuid

import can
import numpy as np
import pytest

from exact.bridge import (
    STATE_ARMED,
    STATE_DISARMED,
    STATE_ESTOP,
    STATE_FAULT,
    FrameLogger,
    SafetyConfig,
    ValveBridge,
    ValveCodec,
    ValveFrame,
    read_log,
    validate_log,
)
from exact.bridge.canlog import main as canlog_main
from exact.config import write_yaml
from exact.constants import NEUTRAL

N = NEUTRAL
CFG = SafetyConfig.symmetric(6000, 20000.0)  # 200 counts per 10 ms tick
DT = 0.01
T0 = 1.7e9  # epoch-like times, as a ROS clock gives them


@pytest.fixture()
def bus_pair():
    channel = f'bridge-{uuid.uuid4().hex}'
    tx = can.Bus(interface='virtual', channel=channel)
    rx = can.Bus(interface='virtual', channel=channel)
    yield tx, rx
    tx.shutdown()
    rx.shutdown()


def _drain(bus: can.BusABC) -> list[can.Message]:
    out = []
    while (msg := bus.recv(timeout=0.0)) is not None:
        out.append(msg)
    return out


def _run_scenario(bridge: ValveBridge, bus: can.BusABC, rng: np.random.Generator, n_ticks: int = 400) -> None:
    """A policy at 10 Hz with junk mixed in, the bridge ticking at 100 Hz; e-stop, a silence, re-arm."""
    t = T0
    bridge.step(t, bus)
    bridge.arm(t)
    for i in range(1, n_ticks):
        t = T0 + i * DT
        if i % 10 == 0 and not 150 <= i < 200:  # 0.5 s of silence from the policy at i = 150..199
            values = rng.integers(0, 16381, 4).tolist()
            if i % 30 == 0:
                values[i % 4] = [math.nan, math.inf, -5, 99999, 8190.5][i % 5]
            bridge.submit(values, t - 0.02, t)
        if i == 250:
            bridge.estop(t)
        if i == 260:
            assert not bridge.arm(t)
            bridge.reset_estop(t)
            bridge.arm(t)
        bridge.step(t, bus)
    bridge.send_neutral(bus, t + DT)


def test_frames_on_a_second_bus_carry_only_in_envelope_values(bus_pair, tmp_path):
    tx, rx = bus_pair
    log_path = tmp_path / 'bridge.log'
    with FrameLogger(log_path) as logger:
        bridge = ValveBridge(CFG, logger=logger)
        _run_scenario(bridge, tx, np.random.default_rng(1))
    frames = _drain(rx)
    assert len(frames) == 401 == bridge.frames_sent
    codec = ValveCodec()
    decoded = [codec.decode(m) for m in frames]
    assert all(isinstance(f, ValveFrame) and f.kind == 'valve' for f in decoded), codec.rejected
    values = np.array([f.values for f in decoded])
    assert np.all((values >= N - 6000) & (values <= N + 6000))
    dev = np.abs(values.astype(int) - N)
    assert np.all(np.diff(dev, axis=0) <= 200)  # deviation grows <= one step per frame
    assert np.any(values != N)  # the policy did move the valves
    assert np.all(values[161:200] == N)  # last command at tick 140: neutral from 140 + 0.2 s + one tick
    assert np.all(values[250:262] == N) and np.all(values[-1] == N)  # e-stop and shutdown
    st = bridge.status(T0 + 4.0)
    assert st.frames_sent == 401 and st.watchdog_trips >= 1 and st.commands_rejected > 0
    assert st.rejected_by_reason.get('estop', 0) + st.rejected_by_reason.get('non_finite', 0) > 0
    # the recording validates offline: no violation, all frames there
    report = validate_log(log_path, CFG)
    assert report.ok, report.violations[:3]
    assert report.valve_frames == 401 and report.counter_skips == 0
    assert len(list(read_log(log_path))) == 401


@pytest.mark.parametrize('suffix', ['.log', '.blf', '.asc'])
def test_validate_log_finds_every_kind_of_violation(tmp_path, suffix):
    codec = ValveCodec()
    path = tmp_path / f'bad{suffix}'
    good = [N, N, N, N]
    frames = []
    t = T0

    def add(values, counter, dt=DT, corrupt=False):
        nonlocal t
        t += dt
        msg = codec.encode_valve(values, counter % 16, timestamp=t)
        if corrupt:
            data = bytearray(msg.data)
            data[0] ^= 0x01
            msg = can.Message(timestamp=t, arbitration_id=msg.arbitration_id, is_extended_id=True, data=data)
        frames.append(msg)

    add(good, 0)
    add([N + 200, N, N, N - 200], 1)  # exactly one step: fine
    add([N + 401, N, N, N], 2)  # +201 on swing: slew
    add([N + 200, N, N, N], 3)  # ramp down: fine
    add([N + 200, N, N, N], 4, corrupt=True)  # checksum
    add([N + 200, N, N, N], 6)  # a frame lost in the log: 2 cycles allowed -> fine
    add([N - 150, N, N, N], 7)  # across neutral, within one step: fine
    add([N - 150, N, N, N], 7)  # counter repeated: frozen sender
    add([N - 150, N, N, N], 8, dt=0.5)  # non-neutral held 0.5 s: stale gap
    add([200, N, N, N], 9)  # outside the envelope, and a slew violation
    add(good, 10)
    frames.append(codec.encode_rc([0, 16380, 0, 16380], 0, timestamp=t + DT))  # operator: not checked
    frames.append(can.Message(timestamp=t + 2 * DT, arbitration_id=0x18FEF100, is_extended_id=True, data=bytes(8)))
    with FrameLogger(path) as logger:
        for m in frames:
            logger.log(m)
    report = validate_log(path, CFG, codec)
    kinds = [(v.index, v.kind) for v in report.violations]
    assert kinds == [
        (2, 'slew'), (4, 'decode:checksum'), (7, 'decode:counter_repeat'), (8, 'stale_gap'),
        (9, 'envelope'), (9, 'slew'),
    ], report.violations
    assert report.valve_frames == 11 and report.rc_frames == 1 and report.other_frames == 1
    # counter 3 -> 6: the corrupted frame 4 and the lost frame 5
    assert report.counter_skips == 2 and not report.ok and '6 violations' in report.summary()


def test_rc_frames_are_decoded_and_never_drive_the_valves(bus_pair):
    tx, rx = bus_pair  # tx: the RC receiver; rx: the bridge's bus
    rc = ValveCodec()
    bridge = ValveBridge(CFG)
    bridge.arm(T0)
    for i in range(5):
        tx.send(rc.encode_rc([0, 16380, 100, 16000], i))
    tx.send(can.Message(arbitration_id=0x123, is_extended_id=False, data=b'\x01'))  # other traffic
    got = [bridge.on_frame(m) for m in _drain(rx)]
    assert [g.values for g in got[:5]] == [(0, 16380, 100, 16000)] * 5 and got[5] is None
    assert bridge.rc_frames_decoded == 5 and bridge.status(T0).frames_rejected == {'standard_id': 1}
    assert bridge.step(T0 + DT).tick.output.tolist() == [N] * 4  # RC frames are not commands
    # our own id from another sender: an address clash, counted
    bridge.on_frame(rc.encode_valve([N] * 4, 0))
    assert bridge.foreign_valve_frames == 1


class _FailingBus(can.BusABC):
    def __init__(self) -> None:
        super().__init__(channel='fail')
        self.sent = 0

    def send(self, msg, timeout=None):
        self.sent += 1
        raise can.CanOperationError('bus off')

    def _recv_internal(self, timeout):
        return None, False


def test_send_error_faults_the_bridge():
    bus = _FailingBus()
    bridge = ValveBridge(CFG)
    bridge.arm(T0)
    bridge.submit([N + 100] * 4, T0, T0)
    step = bridge.step(T0 + DT, bus)
    assert not step.sent and 'bus off' in step.error and bridge.safety.state == STATE_FAULT
    assert bridge.send_errors == 1 and bridge.frames_sent == 0
    assert bridge.step(T0 + 2 * DT).tick.output.tolist() == [N] * 4
    assert bridge.clear_fault(T0 + 3 * DT) and bridge.safety.state == STATE_DISARMED
    bus.shutdown()


def test_status_heartbeat_and_events(bus_pair):
    tx, rx = bus_pair
    bridge = ValveBridge(CFG)
    st = bridge.status(T0)
    assert st.state == STATE_DISARMED and st.last_command_age == -1.0 and st.last_sent == (N,) * 4
    bridge.arm(T0)
    bridge.submit([N + 1000] * 4, T0, T0)
    step = bridge.step(T0 + DT, tx)
    assert step.sent and step.tick.output.tolist() == [N + 200] * 4 and step.message.is_extended_id
    hb = ValveCodec().decode(bridge.heartbeat(T0 + 0.05, tx))
    assert hb.state == STATE_ARMED and hb.command_age == pytest.approx(0.05)
    st = bridge.status(T0 + 0.05)
    assert st.state == STATE_ARMED and st.last_sent == (N + 200,) * 4 and st.last_command_age == pytest.approx(0.05)
    assert (st.commands_received, st.commands_clamped, st.frames_sent) == (1, 1, 1)
    bridge.estop(T0 + 0.06)
    assert bridge.status(T0 + 0.06).state == STATE_ESTOP and not bridge.arm(T0 + 0.07)
    assert bridge.reset_estop(T0 + 0.08) and bridge.disarm(T0 + 0.09) and bridge.fault('x', T0 + 0.1)
    assert bridge.send_neutral(tx, T0 + 0.1) and bridge.last_sent == (N,) * 4
    msgs = _drain(rx)
    assert len(msgs) == 3 and bridge.neutral_message().data != msgs[-1].data  # the counter moved on


def test_canlog_cli_and_bad_paths(tmp_path, capsys):
    codec = ValveCodec()
    ok = tmp_path / 'ok.log'
    with FrameLogger(ok) as lg:
        for i in range(5):
            lg.log(codec.encode_valve([N + 200 * i, N, N, N], i, timestamp=T0 + i * DT))
    bad = tmp_path / 'bad.log'
    with FrameLogger(bad) as lg:
        lg.log(codec.encode_valve([N + 5000, N, N, N], 0, timestamp=T0))
    assert canlog_main([str(ok)]) == 0
    assert canlog_main([str(ok), str(bad)]) == 1
    assert 'slew' in capsys.readouterr().out
    cfg_path = tmp_path / 'safety.yaml'
    write_yaml(cfg_path, {'bridge': {'slew_rate': [1e7, 1e7, 1e7, 1e7]}})
    assert canlog_main([str(bad), '--config', str(cfg_path), '--section', 'bridge']) == 0
    write_yaml(cfg_path, {'bridge': {'slew': 1}})
    assert canlog_main([str(bad), '--config', str(cfg_path), '--section', 'bridge']) == 2
    assert 'safety.yaml' in capsys.readouterr().err
    with pytest.raises(ValueError, match='unsupported CAN log format'):
        FrameLogger(tmp_path / 'x.csv')
    with pytest.raises(FileNotFoundError, match='missing.blf'):
        list(read_log(tmp_path / 'missing.blf'))


def test_blf_log_with_a_digit_heavy_channel_name(tmp_path):
    """python-can's BLF writer chokes on channel names ending in large numbers: the logger copes."""
    import can

    from exact.bridge.canlog import FrameLogger, read_log

    path = tmp_path / 'bus.blf'
    with FrameLogger(path) as log:
        for k in range(5):
            log.log(can.Message(arbitration_id=0x0CFF1080, is_extended_id=True, data=bytes(8), timestamp=1.0 + k,
                                channel='vbus2110368'))
    assert log.frames == 5 and log.write_errors == 0
    assert len(list(read_log(path))) == 5
