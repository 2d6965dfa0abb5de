"""Tests that kill the mutants mutmut left alive in the bridge's safety code (tools/mutation_safety.py).

Each test pins behaviour the other bridge tests did not: boundaries (``<`` vs ``<=``), the texts a fault or a
refused frame reports (BridgeStatus.detail / last_error are what an operator reads), DBC variants the codec
must refuse or honour, counters and defaults. docs/mutation.md lists the mutants that remain (equivalent ones).
"""

from __future__ import annotations

import math
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from exact.bridge import codec as codec_module
from exact.bridge.codec import (
    COUNTER_MODULO,
    EncodeError,
    FrameError,
    Heartbeat,
    RcStatus,
    ValveCodec,
    ValveFrame,
    crc4_interlaken,
    default_dbc_path,
)
from exact.bridge.core import ValveBridge
from exact.bridge.rc import RC_FRESH, RcState
from exact.bridge.safety import (
    STATE_ARMED,
    STATE_DISARMED,
    STATE_ESTOP,
    STATE_FAULT,
    OperatorInput,
    SafetyConfig,
    SafetyStateMachine,
    limit_command,
)
from exact.resources import params_dir

N = 8190
N4 = (N, N, N, N)
#: 29-bit identifiers (the DBC writes them with bit 31, the extended-frame flag, set)
VALVE_ID, RC_ID, RC_STATUS_ID, HEARTBEAT_ID = 0x0CFF1080, 0x0CFF1181, 0x0CFF1381, 0x18FF1280


# ---------------------------------------------------------------------------------------------------- helpers
def _crc4_bitwise(data: bytes) -> int:
    """CRC-4/INTERLAKEN bit by bit (poly x^4 + x + 1, init 0xF, xorout 0xF, MSB first): the reference."""
    reg = 0xF
    for byte in data:
        for i in range(7, -1, -1):
            top = ((reg >> 3) & 1) ^ ((byte >> i) & 1)
            reg = ((reg << 1) & 0xF) ^ (0x3 if top else 0)
    return reg ^ 0xF


def _dbc(tmp_path: Path, name: str, *subs: tuple[str, str]) -> Path:
    """The repository DBC with each ``(old, new)`` replaced once, written to ``tmp_path / name``."""
    text = default_dbc_path().read_text()
    for old, new in subs:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / name
    path.write_text(text)
    return path


def _sealed(codec: ValveCodec, name: str, fields: dict, counter: int = 0, timestamp: float = 0.0,
            dlc: int | None = None) -> can.Message:
    """A frame of message ``name`` with raw ``fields`` packed by cantools (no range check) and a valid CRC."""
    msg = codec.db.get_message_by_name(name)
    payload = msg.encode({**fields, 'counter': counter, 'checksum': 0}, scaling=False, strict=False)
    crc = _crc4_bitwise(payload + msg.frame_id.to_bytes(4, 'little'))
    raw = int.from_bytes(payload, 'little') | crc << msg.get_signal_by_name('checksum').start
    data = raw.to_bytes(8, 'little')
    return can.Message(timestamp=timestamp, arbitration_id=msg.frame_id, is_extended_id=True,
                       data=data if dlc is None else data[:dlc])


def _valves(values=N4) -> dict:
    return dict(zip(('swing', 'boom', 'stick', 'bucket'), values))


@pytest.fixture()
def codec() -> ValveCodec:
    return ValveCodec()  # one per test: decoding is stateful (last counter per id), and mutmut credits each test


# ---------------------------------------------------------------------------------------------------- codec
def test_crc_table_is_the_bitwise_crc():
    # The table is built once at import; build it again to check the generator itself.
    table = codec_module._make_crc4_table()
    assert len(table) == 256
    for b in range(256):
        assert crc4_interlaken(bytes([b])) == _crc4_bitwise(bytes([b]))
        assert (table[0xF0 ^ b] >> 4) ^ 0xF == _crc4_bitwise(bytes([b]))
    assert table == codec_module._CRC4_TABLE


def test_encoded_frames_match_an_independent_packing(codec):
    values = (0, 1, 16380, N)
    for enc, fid in ((codec.encode_valve, VALVE_ID), (codec.encode_rc, RC_ID)):
        msg = enc(values, 5)
        raw = sum(v << (14 * i) for i, v in enumerate(values)) | 5 << 56
        payload = raw.to_bytes(8, 'little')
        raw |= _crc4_bitwise(payload + fid.to_bytes(4, 'little')) << 60
        assert msg.arbitration_id == fid and msg.is_extended_id and msg.dlc == 8
        assert bytes(msg.data) == raw.to_bytes(8, 'little')
        assert msg.timestamp == 0.0
    msg = codec.encode_rc_status(True, 3, estop=True)
    raw = 1 | 1 << 2 | 3 << 56
    raw |= _crc4_bitwise(raw.to_bytes(8, 'little') + RC_STATUS_ID.to_bytes(4, 'little')) << 60
    assert bytes(msg.data) == raw.to_bytes(8, 'little') and msg.timestamp == 0.0
    msg = codec.encode_heartbeat(4, 9, 0.5)
    raw = 4 | 50 << 8 | 9 << 56
    raw |= _crc4_bitwise(raw.to_bytes(8, 'little') + HEARTBEAT_ID.to_bytes(4, 'little')) << 60
    assert bytes(msg.data) == raw.to_bytes(8, 'little') and msg.timestamp == 0.0
    assert codec.encode_heartbeat(1, 0, timestamp=12.5).timestamp == 12.5
    assert codec.encode_rc_status(False, 0, timestamp=3.0).timestamp == 3.0


@pytest.mark.parametrize('call, match', [
    (lambda c: c.encode_valve(N4, 16), r'^ValveCommand\.counter: 16 outside 0\.\.15$'),
    (lambda c: c.encode_valve(N4, -1), r'^ValveCommand\.counter: -1 outside 0\.\.15$'),
    (lambda c: c.encode_rc(N4, 16), r'^RcCommand\.counter: 16 outside 0\.\.15$'),
    (lambda c: c.encode_heartbeat(0, 16), r'^BridgeHeartbeat\.counter: 16 outside 0\.\.15$'),
    (lambda c: c.encode_rc_status(True, 16), r'^RcStatus\.counter: 16 outside 0\.\.15$'),
    (lambda c: c.encode_valve(N4, 1.0), r'^ValveCommand\.counter: expected an integer 0\.\.15, got 1\.0$'),
    (lambda c: c.encode_valve((N, N, N), 0), r'^ValveCommand: expected 4 valve values .*, got 3$'),
    (lambda c: c.encode_valve((N, True, N, N), 0), r'^ValveCommand\.boom: expected an integer count, got True$'),
    (lambda c: c.encode_rc((N, N, N, 16381), 0), r'^RcCommand\.bucket: 16381 outside 0\.\.16380 \[counts\]$'),
    (lambda c: c.encode_heartbeat('x', 0), r"^BridgeHeartbeat\.state: expected an integer, got 'x'$"),
    (lambda c: c.encode_heartbeat(True, 0), r'^BridgeHeartbeat\.state: expected an integer, got True$'),
    (lambda c: c.encode_heartbeat(1.0, 0), r'^BridgeHeartbeat\.state: expected an integer, got 1\.0$'),
    (lambda c: c.encode_heartbeat(0, 0, -0.5), r'^BridgeHeartbeat\.command_age: negative age -0\.5 \[s\]$'),
    (lambda c: c.encode_rc_status(1, 0), r'^RcStatus\.autonomy_enable: expected true or false, got 1$'),
    (lambda c: c.encode_rc_status(True, 0, estop=None), r'^RcStatus\.estop: expected true or false, got None$'),
])
def test_encode_errors_name_the_signal(codec, call, match):
    with pytest.raises(EncodeError, match=match):
        call(codec)


def test_counter_15_is_the_last_valid_one(codec):
    assert codec.check(codec.encode_valve(N4, COUNTER_MODULO - 1)).counter == 15


def test_heartbeat_age_just_below_the_limit_is_kept(codec):
    assert codec.check(codec.encode_heartbeat(1, 0, 2.549)).command_age == pytest.approx(2.54)
    assert codec.check(codec.encode_heartbeat(1, 1, 2.55)).command_age is None
    assert codec.check(codec.encode_heartbeat(1, 2, 0.0)).command_age == 0.0


def test_decoded_frames_carry_every_field(codec):
    got = codec.check(codec.encode_rc_status(False, 7, estop=True, timestamp=4.25))
    assert got == RcStatus(False, True, 7, 4.25, RC_STATUS_ID)
    got = codec.check(codec.encode_rc_status(True, 8, estop=False, timestamp=5.0))
    assert got == RcStatus(True, False, 8, 5.0, RC_STATUS_ID)
    got = codec.check(codec.encode_heartbeat(3, 2, 0.25, timestamp=6.5))
    assert got == Heartbeat(3, pytest.approx(0.25), 2, 6.5, HEARTBEAT_ID)
    got = codec.check(codec.encode_rc((1, 2, 3, 4), 1, timestamp=7.0))
    assert got == ValveFrame('rc', (1, 2, 3, 4), 1, 7.0, RC_ID)


def _reject(codec: ValveCodec, msg: can.Message) -> tuple[str, str]:
    codec.reset_counters()
    with pytest.raises(FrameError) as info:
        codec.check(msg)
    assert codec.decode(msg) is None and codec.last_error == str(info.value)
    return info.value.reason, info.value.detail


def test_refused_frames_say_why(codec):
    assert _reject(codec, can.Message(is_error_frame=True, arbitration_id=VALVE_ID)) == ('error_frame', 'error frame')
    assert _reject(codec, can.Message(is_remote_frame=True, arbitration_id=VALVE_ID, dlc=8)) == (
        'remote_frame', 'remote frame id 0xCFF1080')
    assert _reject(codec, can.Message(is_extended_id=False, arbitration_id=0x123, data=bytes(8))) == (
        'standard_id', '11-bit id 0x123')
    assert _reject(codec, can.Message(arbitration_id=0x1ABC, data=bytes(8))) == (
        'unknown_id', 'id 0x00001ABC not in exact_excavator.dbc')
    assert _reject(codec, _sealed(codec, 'ValveCommand', _valves(), dlc=7)) == (
        'bad_dlc', 'ValveCommand: 7 data bytes, DBC says 8')
    good = codec.encode_valve(N4, 0)
    bad = can.Message(arbitration_id=VALVE_ID, data=bytes(good.data[:7]) + bytes([good.data[7] ^ 0x10]))
    reason, detail = _reject(codec, bad)
    got, want = good.data[7] >> 4 ^ 1, good.data[7] >> 4
    assert (reason, detail) == ('checksum', f'ValveCommand: CRC 0x{got:X}, expected 0x{want:X}')
    assert _reject(codec, _sealed(codec, 'ValveCommand', _valves((N, N, 16381, N)))) == (
        'out_of_range', 'ValveCommand.stick: raw 16381 outside 0..16380')
    assert _reject(codec, _sealed(codec, 'RcStatus', {'autonomy_enable': 1, 'estop': 0, 'reserved': 1})) == (
        'out_of_range', 'RcStatus.reserved: raw 1 must be 0')
    all_ones = (1 << 52) - 1  # the largest raw value of the field: refused by the reserved rule, not the range
    assert _reject(codec, _sealed(codec, 'RcStatus', {'autonomy_enable': 0, 'estop': 0, 'reserved': all_ones})) == (
        'out_of_range', f'RcStatus.reserved: raw {all_ones} must be 0')
    assert codec.rejected['out_of_range'] >= 3 and codec.last_reason == 'out_of_range'


def test_a_counter_half_a_turn_ahead_counts_as_backwards(codec):
    codec.reset_counters()
    assert codec.decode(codec.encode_valve(N4, 0)) is not None
    assert codec.decode(codec.encode_valve(N4, 7)) is not None  # 7 steps: a gap
    with pytest.raises(FrameError) as info:
        codec.check(codec.encode_valve(N4, 15))  # 8 steps after 7
    assert info.value.reason == 'counter_backwards'
    assert info.value.detail == 'ValveCommand: counter 15 after 7 (backwards: a replayed frame or a second sender)'
    with pytest.raises(FrameError, match=r'^counter_repeat: ValveCommand: counter 7 repeated \(frozen sender\?\)$'):
        codec.check(codec.encode_valve(N4, 7))


def test_counter_gaps_are_counted_each_time():
    c = ValveCodec()
    assert c.last_error is None and c.last_reason is None  # nothing refused yet
    for counter in (0, 2, 4, 5):
        assert c.decode(c.encode_valve(N4, counter)) is not None
    assert c.counter_skips['valve'] == 2 and c.decoded['valve'] == 4


def test_default_dbc_path_is_the_params_folders_and_exact_root_comes_first(tmp_path, monkeypatch):
    shipped = default_dbc_path()
    assert shipped == params_dir() / 'can' / 'exact_excavator.dbc' and shipped.is_file()
    monkeypatch.setenv('EXACT_ROOT', str(tmp_path))  # no params/ there: the next place is used
    assert default_dbc_path() == shipped
    (tmp_path / 'params' / 'can').mkdir(parents=True)
    (tmp_path / 'params' / 'can' / 'exact_excavator.dbc').write_text(shipped.read_text())
    assert default_dbc_path() == tmp_path / 'params' / 'can' / 'exact_excavator.dbc'
    assert ValveCodec().dbc_path == tmp_path / 'params' / 'can' / 'exact_excavator.dbc'


def test_a_dbc_with_another_file_name_still_loads_as_dbc(tmp_path):
    path = tmp_path / 'bus.txt'
    path.write_text(default_dbc_path().read_text())
    assert ValveCodec(path).valve.frame_id == VALVE_ID


COUNTER_V = 'SG_ counter : 56|4@1+'
BAD_DBCS = [
    ('be_counter.dbc', [(COUNTER_V, 'SG_ counter : 59|4@0+')],
     r"be_counter\.dbc: message ValveCommand needs an unsigned little-endian 4-bit signal 'counter'$"),
    ('signed_counter.dbc', [(COUNTER_V, 'SG_ counter : 56|4@1-')],
     r"signed_counter\.dbc: message ValveCommand needs an unsigned little-endian 4-bit signal 'counter'$"),
    ('short_counter.dbc', [(COUNTER_V, 'SG_ counter : 56|3@1+')], r"short_counter\.dbc: .*4-bit signal 'counter'$"),
    ('no_counter.dbc', [(COUNTER_V, 'SG_ cnt : 56|4@1+')], r"no_counter\.dbc: .*4-bit signal 'counter'$"),
    ('be_state.dbc', [('SG_ state : 0|8@1+', 'SG_ state : 7|8@0+')],
     r'be_state\.dbc: BridgeHeartbeat\.state: only little-endian \(Intel\) signals are supported$'),
    ('overlap.dbc', [('SG_ boom : 14|14@1+', 'SG_ boom : 10|14@1+')],
     r'overlap\.dbc: cannot load DBC: .*overlapping'),
    ('rc_lacks.dbc', [('SG_ bucket : 42|14@1+ (1,0) [0|16380] "counts" AutonomyPC',
                       'SG_ shovel : 42|14@1+ (1,0) [0|16380] "counts" AutonomyPC')],
     r"rc_lacks\.dbc: message RcCommand lacks valve signal\(s\) \['bucket'\]$"),
    ('no_rc.dbc', [('RcCommand:', 'RcCmd:')], r"no_rc\.dbc: DBC has no message 'RcCommand'$"),
    ('no_hb.dbc', [('BridgeHeartbeat:', 'Heartbeat:')], r"no_hb\.dbc: DBC has no message 'BridgeHeartbeat'$"),
    ('no_status.dbc', [('RcStatus:', 'RcState:')], r"no_status\.dbc: DBC has no message 'RcStatus'$"),
]


@pytest.mark.parametrize('name, subs, match', BAD_DBCS, ids=[b[0] for b in BAD_DBCS])
def test_unusable_dbcs_are_refused_naming_file_and_signal(tmp_path, name, subs, match):
    path = _dbc(tmp_path, name, *subs)
    with pytest.raises(ValueError, match=match):
        ValveCodec(path)


def test_a_standard_id_message_is_refused(tmp_path):
    path = tmp_path / 'std.dbc'
    path.write_text(default_dbc_path().read_text().replace(str(VALVE_ID | 1 << 31), '256'))
    with pytest.raises(ValueError, match=r'std\.dbc: message ValveCommand must use a 29-bit extended identifier$'):
        ValveCodec(path)


def test_dbc_ranges_in_physical_units_are_checked_as_raw_values(tmp_path):
    # swing: raw = (physical - 100) / 2, physical 300..16000 -> raw 100..7950; the codec sends raw counts.
    path = _dbc(tmp_path, 'scaled.dbc',
                ('SG_ swing : 0|14@1+ (1,0) [0|16380]', 'SG_ swing : 0|14@1+ (2,100) [300|16000]'),
                ('SG_ autonomy_enable : 0|2@1+ (1,0) [0|1]', 'SG_ autonomy_enable : 0|2@1+ (0.5,0) [0|0.5]'))
    c = ValveCodec(path, check_counter=False)
    for raw, ok in ((99, False), (100, True), (7950, True), (7951, False)):
        frame = c.decode(_sealed(c, 'ValveCommand', _valves((raw, N, N, N))))
        assert (frame is not None) == ok, raw
        if ok:
            assert frame.values == (raw, N, N, N)
    assert c.check(c.encode_valve((100, N, N, N), 0)).values == (100, N, N, N)  # raw, not scaled
    assert c.check(c.encode_valve((7950, 1, 2, 3), 1)).values == (7950, 1, 2, 3)
    assert c.check(c.encode_rc_status(True, 2)).enable is True


def test_a_dbc_narrower_than_the_valve_range_is_enforced(tmp_path):
    path = _dbc(tmp_path, 'narrow.dbc', ('SG_ swing : 0|14@1+ (1,0) [0|16380]', 'SG_ swing : 0|14@1+ (1,0) [0|10000]'),
                ('SG_ counter : 56|4@1+ (1,0) [0|15] "" AutonomyPC,DBWController\n SG_ checksum : 60|4@1+ (1,0) '
                 '[0|15] "" AutonomyPC,DBWController\n\nBO_ 2566853248',
                 'SG_ counter : 56|4@1+ (1,0) [0|7] "" AutonomyPC,DBWController\n SG_ checksum : 60|4@1+ (1,0) '
                 '[0|15] "" AutonomyPC,DBWController\n\nBO_ 2566853248'))
    c = ValveCodec(path)
    with pytest.raises(EncodeError, match=r'^ValveCommand: .*swing.*10000'):
        c.encode_valve((10001, N, N, N), 0)
    assert c.check(c.encode_valve((10000, N, N, N), 0)).values[0] == 10000
    with pytest.raises((EncodeError, cantools.database.EncodeError), match='counter'):
        c.encode_rc_status(True, 8)  # RcStatus counter limited to 0..7 by this DBC
    assert math.isfinite(c.check(c.encode_rc_status(True, 7)).timestamp)


# ---------------------------------------------------------------------------------------------------- safety
CFG = SafetyConfig.symmetric(6000, 20000.0)  # 200 counts per 10 ms tick


def _counts(sm: SafetyStateMachine, **expected: int) -> None:
    got = {k: getattr(sm.counters, k) for k in expected}
    assert got == expected


def test_config_scalars_apply_to_every_joint_and_defaults():
    cfg = SafetyConfig(envelope_min=2190, envelope_max=14190, slew_rate=5000)
    assert cfg.envelope_min == (2190,) * 4 and cfg.envelope_max == (14190,) * 4 and cfg.slew_rate == (5000.0,) * 4
    sm = SafetyStateMachine(cfg)  # the machine works on the normalised tuples
    sm.arm(0.0)
    sm.submit((16000, 0, N, N), 0.0, 0.0)
    assert tuple(sm.tick(0.0).output) == (N + 50, N - 50, N, N)
    assert SafetyConfig.symmetric() == SafetyConfig()
    sym = SafetyConfig.symmetric(1000, 5000.0)
    assert sym.envelope_min == (N - 1000,) * 4 and sym.envelope_max == (N + 1000,) * 4
    assert sym.slew_rate == (5000.0,) * 4


@pytest.mark.parametrize('kwargs', [
    {'control_period_s': 0.2, 'watchdog_timeout_s': 0.2},
    {'max_future_s': 0.0},
    {'takeover_threshold': 1},
    {'takeover_threshold': N},
    {'envelope_min': N, 'envelope_max': N},
])
def test_config_boundaries_accepted(kwargs):
    SafetyConfig(**kwargs)


@pytest.mark.parametrize('kwargs, match', [
    ({'envelope_max': (N, N, N)}, r'^envelope_max: expected 4 values .*got 3$'),
    ({'envelope_max': (N, N, N, 9000.5)}, r'^envelope_max\.bucket: expected an integer count, got 9000\.5$'),
    ({'envelope_min': (True, N, N, N)}, r'^envelope_min\.swing: expected a number, got True$'),
    ({'envelope_max': (N, 'x', N, N)}, r"^envelope_max\.boom: expected a number, got 'x'$"),
    ({'slew_rate': (1.0, 2.0)}, r'^slew_rate: expected 4 values .*got 2$'),
    ({'slew_rate': (1.0, 2.0, None, 3.0)}, r'^slew_rate\.stick: expected a number, got None$'),
    ({'watchdog_timeout_s': True}, r'^watchdog_timeout_s: True must be a positive finite number \[s\]$'),
    ({'rc_timeout_s': 0.0}, r'^rc_timeout_s: 0\.0 must be a positive finite number \[s\]$'),
    ({'max_future_s': True}, r'^max_future_s: True must be a finite number >= 0 \[s\]$'),
    ({'takeover_threshold': 0}, r'^takeover_threshold: 0 must be an integer in 1\.\.8190 \[counts\]$'),
    ({'takeover_threshold': 1.5}, r'^takeover_threshold: 1\.5 must be an integer'),
    ({'takeover_threshold': True}, r'^takeover_threshold: True must be an integer'),
    ({'takeover_threshold': N + 1}, r'^takeover_threshold: 8191 must be'),
    ({'require_consent': 1}, r'^require_consent: 1 must be true or false$'),
])
def test_config_errors_name_the_field_exactly(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SafetyConfig(**kwargs)


def test_limit_command_steps_next_to_neutral():
    cfg = SafetyConfig.symmetric(6000, 200.0)  # 2 counts per 10 ms
    # one count above neutral, moving up: grows from 1 (same side), not from 0
    assert tuple(limit_command((N + 5,) * 4, (N + 1,) * 4, cfg, 0.01)[0]) == (N + 3,) * 4
    assert tuple(limit_command((N - 5,) * 4, (N - 1,) * 4, cfg, 0.01)[0]) == (N - 3,) * 4
    # no time step: a move toward neutral is still immediate, a move away is not made at all
    assert tuple(limit_command((N + 1,) * 4, (N + 5,) * 4, cfg, 0.0)[0]) == (N + 1,) * 4
    assert tuple(limit_command((N + 1,) * 4, N4, cfg, 0.0)[0]) == N4
    assert tuple(limit_command((N - 1,) * 4, N4, cfg, 0.0)[0]) == N4
    out, flags = limit_command((N + 1,) * 4, N4, cfg, 0.0)
    assert flags.slewed == (True,) * 4 and flags.clamped == (False,) * 4


def test_limit_command_takes_any_array_of_four_and_missing_values():
    out, flags = limit_command(np.full((1, 4), N + 100), np.full((1, 4), N), FAST, 0.01)  # a batch row
    assert tuple(out) == (N + 100,) * 4
    out, flags = limit_command([None, N + 10, N, N], N4, FAST, 0.01)  # None: not a number, like NaN
    assert tuple(out) == (N, N + 10, N, N) and flags.invalid == (True, False, False, False)
    with pytest.raises(ValueError, match='previous output must be finite'):
        limit_command(N4, [N, None, N, N], FAST, 0.01)


FAST = SafetyConfig.symmetric(6000, 2.0e6)


def test_fresh_machine_reports():
    sm = SafetyStateMachine(CFG)
    assert sm.detail == 'disarmed' and sm.state_name == 'DISARMED' and sm.estop_latched is False
    assert sm.target is None and sm.output == N4 and sm.source is None and sm.operator is None
    assert sm.fault_reason is None and sm.last_command_age(0.0) == -1.0
    t = sm.tick(0.0)
    assert t.changed is False and t.clamped is False and t.slewed is False and t.watchdog_tripped is False
    assert t.neutral_reason == 'disarmed' and t.output.dtype == np.uint16 and not t.output.flags.writeable


def _ev(r) -> tuple:
    return (r.ok, r.reason)


def test_event_results_and_details():
    sm = SafetyStateMachine(CFG)
    assert _ev(sm.disarm(0.0)) == (True, 'already disarmed') and sm.detail == 'disarmed'
    assert _ev(sm.reset_estop(0.0)) == (True, 'no estop latched')
    assert _ev(sm.clear_fault(0.0)) == (True, 'no fault')
    assert _ev(sm.submit(N4, 0.0, 0.0)) == (False, 'not_armed')
    assert _ev(sm.arm(0.01)) == (True, 'armed') and sm.detail == 'armed, waiting for a command'
    assert _ev(sm.arm(0.01)) == (True, 'already armed')
    t = sm.tick(0.02)
    assert (t.state, t.neutral_reason) == (STATE_ARMED, 'no_command')
    assert _ev(sm.submit((N + 1000, N, N, N - 7000), 0.02, 0.02, source='a')) == (True, 'accepted')
    assert sm.detail == 'armed' and sm.source == 'a' and sm.target == (N + 1000, N, N, N - 7000)
    t = sm.tick(0.03)
    assert tuple(t.output) == (N + 200, N, N, N - 200) and t.neutral_reason == ''
    assert t.clamped is True and t.slewed is True and t.changed is True
    assert t.output.dtype == np.uint16 and not t.output.flags.writeable
    assert _ev(sm.submit(N4, 0.03, 0.03, source='b')) == (False, 'foreign_source')
    why = "second command source: command from 'b' while locked to 'a'"
    assert sm.state == STATE_FAULT and sm.detail == f'fault: {why}' and sm.fault_reason == why
    assert _ev(sm.arm(0.04)) == (False, f'fault: {why} (clear_fault first)')
    assert sm.tick(0.04).neutral_reason == 'fault'
    assert _ev(sm.fault('', 0.05)) == (True, 'fault: unspecified fault') and sm.detail == 'fault: unspecified fault'
    assert _ev(sm.clear_fault(0.06)) == (True, 'fault cleared: disarmed') and sm.detail == 'disarmed (fault cleared)'
    assert _ev(sm.estop(0.07)) == (True, 'estop latched') and sm.detail == 'estop latched'
    assert _ev(sm.arm(0.08)) == (False, 'estop latched: reset_estop first (leads to DISARMED)')
    assert _ev(sm.disarm(0.085)) == (True, 'already disarmed') and sm.detail == 'estop latched'
    assert _ev(sm.fault('bus', 0.09)) == (True, 'fault: bus') and sm.detail == 'estop latched'
    assert _ev(sm.clear_fault(0.095)) == (True, 'fault cleared: disarmed') and sm.detail == 'estop latched'
    sm.fault('bus', 0.096)
    assert _ev(sm.reset_estop(0.1)) == (True, 'estop reset: disarmed') and sm.detail == 'fault: bus'
    assert sm.estop_latched is False and sm.state == STATE_FAULT
    assert _ev(sm.disarm(0.105)) == (True, 'already disarmed') and sm.detail == 'fault: bus'
    sm.clear_fault(0.11)
    sm.estop(0.111)
    assert _ev(sm.reset_estop(0.112)) == (True, 'estop reset: disarmed') and sm.detail == 'disarmed (estop reset)'
    assert _ev(sm.arm(0.12)) == (True, 'armed')
    assert _ev(sm.disarm(0.13)) == (True, 'disarmed') and sm.detail == 'disarmed'
    _counts(sm, commands_received=3, commands_accepted=1, commands_rejected=2, commands_clamped=1, estops=2,
            faults=3, arms_refused=2, ticks=3, ticks_clamped=1, ticks_slewed=1)


def test_watchdog_details_and_counts():
    sm = SafetyStateMachine(CFG)
    sm.arm(1.0)
    t = sm.tick(1.25)
    assert t.watchdog_tripped is True and t.neutral_reason == 'watchdog'
    assert sm.detail == 'watchdog: nothing accepted for 0.250 s since arming (timeout 0.2 s)'
    assert sm.target is None
    sm.submit((N + 500,) * 4, 1.3, 1.3)
    sm.tick(1.3)
    t = sm.tick(1.75)
    assert sm.detail == 'watchdog: nothing accepted for 0.450 s since command (timeout 0.2 s)'
    assert sm.target is None and t.changed is True
    assert sm.tick(1.76).changed is False
    _counts(sm, watchdog_trips=2)


def test_watchdog_trip_found_at_submit_leaves_neutral_as_the_ramp_start():
    sm = SafetyStateMachine(CFG)
    sm.arm(0.0)
    sm.submit((N + 1000,) * 4, 0.0, 0.0)
    sm.tick(0.0)
    assert sm.submit((N + 1000,) * 4, 0.5, 0.5)  # the trip is found here, before any tick
    assert sm.output == N4
    assert tuple(sm.tick(0.5).output) == (N + 200,) * 4


def test_tick_gap_exactly_the_timeout_keeps_the_ramp():
    cfg = SafetyConfig.symmetric(6000, 80.0, watchdog_timeout_s=0.25, control_period_s=0.125)  # 10 per tick
    sm = SafetyStateMachine(cfg)
    sm.arm(0.0)
    sm.submit((N + 1000,) * 4, 0.0, 0.0)
    assert tuple(sm.tick(0.0).output) == (N + 10,) * 4
    sm.submit((N + 1000,) * 4, 0.125, 0.125)
    assert tuple(sm.tick(0.25).output) == (N + 20,) * 4  # dt = timeout exactly: still a ramp, no restart


def test_counters_count_every_event():
    sm = SafetyStateMachine(CFG)
    sm.arm(0.0)
    sm.submit((N + 7000,) * 4, 0.0, 0.0)  # clamped at submit and slewed later: counted once
    for i in range(3):
        sm.tick(0.01 * i)
    sm.submit((N - 500,) * 4, 0.03, 0.03)  # inside the envelope, slewed over two ticks: counted once
    assert tuple(sm.tick(0.04).output) == (N - 200,) * 4
    assert tuple(sm.tick(0.05).output) == (N - 400,) * 4
    sm.submit((N,) * 3, 0.06, 0.06)
    sm.submit((N,) * 3, 0.06, 0.06)
    _counts(sm, ticks=5, ticks_clamped=3, ticks_slewed=5, commands_clamped=2, commands_rejected=2,
            commands_accepted=2)
    sm.submit((0, N, N, N), 0.061, 0.061)  # clamped at submit again
    _counts(sm, commands_clamped=3)
    assert sm.counters.rejected_by_reason['bad_shape'] == 2
    sm.fault('a', 0.07)
    sm.clear_fault(0.08)
    sm.fault('b', 0.09)
    _counts(sm, faults=2)


def test_rejection_reasons_of_mixed_values():
    sm = SafetyStateMachine(CFG)
    sm.arm(0.0)
    assert sm.submit((math.nan, 'x', N, N), 0.0, 0.0).reason == 'bad_type'  # the worst problem over all joints
    assert sm.submit((math.inf, 8190.5, N, N), 0.0, 0.0).reason == 'non_finite'
    assert sm.submit((8190.5, 20000, N, N), 0.0, 0.0).reason == 'non_integer'
    assert sm.submit(N4, 1.0, 1.0, stamp_now=True).reason == 'bad_stamp'
    assert sm.submit(N4, 1.0, 1.0, stamp_now=math.nan).reason == 'bad_stamp'


def test_time_faults_report_and_reset_the_time_base():
    sm = SafetyStateMachine(CFG)
    t = sm.tick(None)  # not a number: a fault, never an exception
    assert t.state == STATE_FAULT and t.watchdog_tripped is False and sm.detail == 'fault: time not finite: None'
    assert _ev(sm.clear_fault(0.0)) == (True, 'fault cleared: disarmed')
    sm.tick(10.0)
    assert _ev(sm.arm(math.nan)) == (False, 'fault: time not finite: nan')
    sm.arm(math.nan)
    _counts(sm, arms_refused=2)
    assert _ev(sm.clear_fault(5.0)) == (True, 'fault cleared: disarmed')  # a clock fault: 5.0 is the new base
    assert sm.last_command_age(6.0) == -1.0
    sm.arm(5.0)
    sm.submit(N4, 5.0, 5.0)
    assert sm.submit(N4, 5.1, 4.0).reason == 'bad_time'
    assert sm.detail == 'fault: time went backwards: 4.0 after 5.0 [s]'
    assert sm.clear_fault(3.0)  # a clock fault again: new base
    sm.fault('bus', 10.0)  # not a clock fault: the time base stays
    r = sm.clear_fault(9.0)
    assert _ev(r) == (False, 'fault: time went backwards: 9.0 after 10.0 [s]') and sm.state == STATE_FAULT
    assert sm.clear_fault(9.5)  # clock fault from clear_fault(9.0): new base
    sm.fault('bus', 20.0)
    assert not sm.clear_fault(19.0)  # the flag of the previous clock fault did not stay set


def test_fresh_machine_clear_fault_keeps_the_time_base():
    sm = SafetyStateMachine(CFG)
    sm.tick(10.0)
    sm.fault('x')
    assert not sm.clear_fault(9.0)


@pytest.mark.parametrize('event', ['disarm', 'estop', 'fault', 'foreign_source', 'reset_estop'])
def test_events_with_a_time_advance_the_clock(event):
    sm = SafetyStateMachine(CFG)
    if event == 'reset_estop':
        sm.estop()
        sm.reset_estop(10.0)
    elif event in ('fault', 'foreign_source'):
        r = getattr(sm, event)('x', 10.0)
        if event == 'foreign_source':
            assert _ev(r) == (False, 'foreign_source') and sm.counters.rejected_by_reason['foreign_source'] == 1
        assert not sm.clear_fault(9.0)  # the fault carried its time: 9.0 is earlier
        sm.clear_fault(10.0)
    else:
        getattr(sm, event)(10.0)
        sm.reset_estop(10.0)
    assert not sm.arm(9.0) and 'time went backwards: 9.0 after 10.0' in sm.detail


def test_events_without_a_time_never_fault():
    sm = SafetyStateMachine(CFG)
    sm.tick(10.0)
    sm.disarm()
    assert sm.state == STATE_DISARMED
    sm.estop()
    assert sm.state == STATE_ESTOP
    sm.estop(5.0)  # an earlier time is ignored, not recorded
    sm.reset_estop(10.0)
    assert sm.state == STATE_DISARMED
    sm.fault('x', 5.0)
    assert sm.clear_fault(10.0)
    sm.foreign_source('y')
    assert sm.detail == 'fault: second command source: y'


def test_disarm_and_estop_clear_the_target_and_output():
    sm = SafetyStateMachine(FAST)
    sm.arm(0.0)
    sm.submit((N + 100,) * 4, 0.0, 0.0)
    assert tuple(sm.tick(0.0).output) == (N + 100,) * 4
    sm.disarm(0.01)
    assert sm.output == N4 and sm.target is None and sm.state == STATE_DISARMED


# ------------------------------------------------------------------------------------ consent and operator
HELD = OperatorInput(N4, enable=True)
RELEASED = OperatorInput(N4, enable=False)


def _consent(**kw) -> SafetyStateMachine:
    sm = SafetyStateMachine(SafetyConfig(require_consent=True, **kw))
    sm.arm_on_enable = True
    return sm


def _press(sm: SafetyStateMachine, t: float, op: OperatorInput = HELD) -> str:
    sm.observe_operator(RELEASED, t)
    return sm.observe_operator(op, t + 0.001)


def test_consent_texts():
    sm = _consent()
    assert sm.consent() == 'no consent: remote control lost (no fresh RC frames)'
    sm.observe_operator(RELEASED, 0.0)
    assert sm.consent() == 'no consent: autonomy enable not held on the remote control'
    sm.arm_on_enable = False
    sm.observe_operator(OperatorInput((N + 2000, N, N, N), enable=True), 0.01)
    assert sm.consent() == 'no consent: an RC lever is deflected'
    sm.observe_operator(HELD, 0.02)
    assert sm.consent() == ''
    assert sm.arm(0.03) and sm.disarm(0.04)
    assert sm.consent() == 'no consent: release the autonomy enable, then press it again (each arming needs a press)'


def test_machine_does_not_arm_on_the_enable_unless_told():
    sm = SafetyStateMachine(SafetyConfig(require_consent=True))
    assert sm.arm_on_enable is False
    _press(sm, 0.0)
    assert sm.state == STATE_DISARMED
    sm.arm_on_enable = True  # the enable held since before: not a press
    sm.observe_operator(HELD, 0.01)
    assert sm.state == STATE_DISARMED
    assert _press(sm, 0.02) == 'armed'


def test_an_enable_held_at_start_is_a_refused_arming():
    sm = _consent()
    assert sm.observe_operator(HELD, 0.0) == ''  # a press the bridge did not see begin: refused, counted
    assert sm.state == STATE_DISARMED and sm.counters.arms_refused == 1
    assert _press(sm, 0.01) == 'armed' and sm.counters.arms_refused == 1


def test_takeover_and_consent_loss_details_and_counts():
    sm = _consent()
    assert _press(sm, 0.0) == 'armed'
    lever = OperatorInput((N + 1500, N, N, N), enable=True)
    assert sm.observe_operator(lever, 0.01) == 'takeover'
    assert sm.detail == 'operator takeover: RC lever past the threshold, autonomy disarmed'
    assert _press(sm, 0.02) == 'armed'
    assert sm.observe_operator(lever, 0.03) == 'takeover'
    _counts(sm, takeovers=2)
    assert _press(sm, 0.04) == 'armed'
    assert sm.observe_operator(RELEASED, 0.05) == 'consent_lost'
    assert sm.detail == 'disarmed: autonomy enable released'
    assert _press(sm, 0.06) == 'armed'
    assert sm.observe_operator(None, 0.07) == 'consent_lost' and sm.detail == 'disarmed: remote control lost'
    _counts(sm, consent_losses=2)


def test_rc_estop_advances_the_clock():
    sm = _consent()
    sm.observe_operator(OperatorInput(N4, enable=False, estop=True), 10.0)
    assert sm.state == STATE_ESTOP
    sm.reset_estop(9.0)
    assert sm.state == STATE_FAULT and 'time went backwards' in sm.detail


def test_operator_output_is_clamped_on_both_sides_and_counted():
    sm = _consent()
    sm.arm_on_enable = False
    sm.observe_operator(OperatorInput((0, 16380, N - 10, N + 10), enable=False), 0.0)
    t = sm.tick(0.0)
    assert tuple(t.output) == (N - 6000, N + 6000, N - 10, N + 10) and t.neutral_reason == ''
    sm.tick(0.01)
    _counts(sm, operator_ticks=2)
    sm.observe_operator(None, 0.02)
    assert sm.tick(0.02).neutral_reason == 'rc_lost'


# ---------------------------------------------------------------------------------------------------- core
class _Bus:
    """Records every ``send`` (message and timeout); raises ``exc`` when set."""

    def __init__(self, exc: BaseException | None = None) -> None:
        self.exc, self.sent, self.timeouts = exc, [], []

    def send(self, msg, timeout=None):
        self.timeouts.append(timeout)
        if self.exc is not None:
            raise self.exc
        self.sent.append(msg)


class _Log:
    def __init__(self, fail: bool = False) -> None:
        self.fail, self.frames = fail, []

    def log(self, msg):
        if self.fail:
            raise OSError('disk full')
        self.frames.append(msg)


def _armed_bridge(cfg: SafetyConfig = FAST, **kw) -> ValveBridge:
    b = ValveBridge(cfg, **kw)
    assert b.arm(0.0)
    return b


def test_bridge_defaults_and_arguments(tmp_path):
    b = ValveBridge()
    assert b.send_timeout_s == 0.005 and b.config == SafetyConfig()
    st = b.status(0.0)
    assert (st.rc_frames_decoded, st.foreign_valve_frames, st.receive_errors, st.send_errors, st.frames_sent) == (
        0, 0, 0, 0, 0)
    assert st.last_error == '' and st.source == '' and st.detail == 'disarmed' and st.last_sent == N4
    assert b.sources.identify(['gid-a'], 1) == ('gid-a', '')
    assert b.sources.identify(['gid-b', 'gid-a'], None) == (None, '2 publishers on the command topic: gid-a, gid-b')
    codec = ValveCodec()
    assert ValveBridge(codec=codec).codec is codec
    path = tmp_path / 'copy.dbc'
    path.write_text(default_dbc_path().read_text())
    assert ValveBridge(dbc_path=path).codec.dbc_path == path


def test_bridge_counters_and_timeouts_on_the_bus():
    b = _armed_bridge(send_timeout_s=0.007)
    bus = _Bus()
    decoder = ValveCodec()
    for i in range(17):
        b.step(0.01 * i, bus)
    assert [decoder.check(m).counter for m in bus.sent] == [*range(16), 0]
    hb = [decoder.check(b.heartbeat(0.2 + 0.01 * i, bus)).counter for i in range(17)]
    assert hb == [*range(16), 0] and set(bus.timeouts) == {0.007}
    m = b.heartbeat(1.5)
    assert m.timestamp == 1.5
    assert b.neutral_message().timestamp == 0.0 and b.neutral_message(3.0).timestamp == 3.0
    b.send_neutral(bus)
    assert bus.sent[-1].timestamp == 0.0
    b.send_neutral(bus, 4.0)
    assert bus.sent[-1].timestamp == 4.0 and b.last_sent == N4


def test_heartbeat_command_age():
    b = _armed_bridge()
    codec = ValveCodec()
    assert codec.check(b.heartbeat(0.0)).command_age is None  # nothing accepted yet
    b.submit(N4, 1.0, 1.0)
    assert codec.check(b.heartbeat(1.0)).command_age == 0.0
    assert codec.check(b.heartbeat(1.5)).command_age == pytest.approx(0.5)


def test_step_without_a_bus_counts_the_output_as_sent():
    b = _armed_bridge()
    b.submit((N + 100,) * 4, 0.0, 0.0)
    step = b.step(0.0)
    assert step.sent is False and step.error == '' and b.safety.state == STATE_ARMED
    assert b.last_sent == (N + 100,) * 4 and b.status(0.0).last_sent == (N + 100,) * 4


def test_a_failed_send_keeps_last_sent_and_faults_at_that_time():
    b = _armed_bridge()
    bus = _Bus()
    b.submit((N + 100,) * 4, 0.0, 0.0)
    b.step(0.0, bus)
    bus.exc = OSError('no buffer')
    b.submit((N + 200,) * 4, 0.01, 0.01)
    step = b.step(5.0, bus)
    assert step.sent is False and step.error == 'CAN send failed: OSError: no buffer'
    assert b.last_sent == (N + 100,) * 4
    assert b.safety.detail == 'fault: CAN send failed: OSError: no buffer' and b.last_error == step.error
    assert not b.clear_fault(4.0)  # the fault carried the time: 4.0 is earlier


def test_heartbeat_send_error_faults_and_names_itself():
    b = _armed_bridge()
    log = _Log()
    b.logger = log
    b.heartbeat(5.0, _Bus(OSError('gone')))
    assert b.last_error == 'CAN send failed (heartbeat): OSError: gone' and b.send_errors == 1
    assert b.safety.detail == 'fault: CAN send failed (heartbeat): OSError: gone'
    assert len(log.frames) == 1 and log.frames[0].arbitration_id == HEARTBEAT_ID
    assert not b.clear_fault(4.0)


def test_log_failure_is_reported():
    b = _armed_bridge(logger=_Log(fail=True))
    b.step(0.0, _Bus())
    assert b.last_error == "bus log write failed: OSError('disk full')" and b.safety.state == STATE_ARMED


def test_internal_error_step_result():
    b = _armed_bridge()
    bus = _Bus()
    b.step(0.0, bus)

    def broken(now):
        raise ZeroDivisionError('boom')

    b.safety.tick = broken
    step = b.step(0.01, bus)
    t = step.tick
    assert tuple(t.output) == N4 and t.state == STATE_FAULT and t.clamped is False and t.slewed is False
    assert t.watchdog_tripped is False and t.neutral_reason == 'fault' and t.changed is True
    assert step.message is bus.sent[-1] and step.sent is True
    assert step.error == 'internal error: ZeroDivisionError: boom'
    assert b.safety.detail == 'fault: internal error: ZeroDivisionError: boom'
    assert b.last_sent == N4 and b.status(0.01).last_sent == N4


def test_bridge_events_pass_time_and_arguments_on():
    b = ValveBridge(FAST)
    b.disarm(10.0)
    assert not b.arm(9.0) and 'time went backwards: 9.0 after 10.0' in b.safety.detail
    b.clear_fault(10.0)
    b.estop(11.0)
    b.reset_estop(10.5)  # before the e-stop's time: a clock fault
    assert b.safety.state == STATE_FAULT and 'time went backwards: 10.5 after 11.0' in b.safety.detail
    b.clear_fault(12.0)
    b.estop(12.0)
    b.reset_estop(13.0)
    assert not b.arm(12.5)
    b.clear_fault(13.0)
    assert _ev(b.fault('bus', 14.0)) == (True, 'fault: bus') and b.safety.detail == 'fault: bus'
    assert not b.clear_fault(13.5)
    b.clear_fault(15.0)
    b.arm(15.0)
    assert b.submit(N4, 100.0, 15.0, stamp_now=100.0, source='a')  # stamp on its own clock
    assert b.safety.source == 'a' and b.status(15.0).source == 'a'


def _rc_frames(codec: ValveCodec, k: int, levers=N4, enable=True, ts=0.0) -> list[can.Message]:
    return [codec.encode_rc(levers, k % 16, timestamp=ts), codec.encode_rc_status(enable, k % 16, timestamp=ts)]


def test_on_frame_counts_logs_and_explains():
    log = _Log()
    b = ValveBridge(SafetyConfig(rc_timeout_s=0.25), logger=log)
    tx = ValveCodec()
    assert b.on_frame(tx.encode_rc(N4, 0, timestamp=9.75), now=0.0, wall_now=10.0) is not None  # exactly 0.25 s old
    assert b.on_frame(tx.encode_rc(N4, 1, timestamp=9.5), now=0.0, wall_now=10.0) is None
    assert b.codec.last_reason == 'stale_frame' and b.codec.last_error == 'stale_frame: rc frame stamped 0.500 s ago'
    assert b.on_frame(tx.encode_rc(N4, 2, timestamp=9.75), now=0.0, wall_now=10.0) is None  # same stamp: too early
    assert b.codec.last_reason == 'too_early'
    assert b.codec.last_error == 'too_early: rc frame 0.0 ms after the previous one'
    assert b.on_frame(tx.encode_rc(N4, 3, timestamp=9.755), now=0.0, wall_now=10.0) is None
    assert b.codec.last_error == 'too_early: rc frame 5.0 ms after the previous one'
    b.rc_min_interval_s = 0.015625
    assert b.on_frame(tx.encode_rc(N4, 4, timestamp=9.765625), now=0.0, wall_now=10.0) is not None  # exactly apart
    bad = tx.encode_rc(N4, 5, timestamp=9.78125)
    bad = can.Message(arbitration_id=bad.arbitration_id, data=bytes(bad.data[:7]) + bytes([bad.data[7] ^ 0x10]),
                      timestamp=bad.timestamp)
    assert b.on_frame(bad, now=0.0, wall_now=10.0) is None and b.codec.last_reason == 'checksum'
    # a refused frame sets no reference for the next one
    assert b.on_frame(tx.encode_rc(N4, 6, timestamp=9.78125 + 0.005), now=0.0, wall_now=10.0) is not None
    assert b.on_frame(tx.encode_valve(N4, 0, timestamp=9.8), now=0.0, wall_now=10.0) is not None
    assert b.on_frame(tx.encode_valve(N4, 1, timestamp=9.8), now=0.0, wall_now=10.0) is not None
    st = b.status(0.0)
    assert (st.rc_frames_decoded, st.foreign_valve_frames) == (3, 2)
    assert st.frames_rejected == {'stale_frame': 1, 'too_early': 2, 'checksum': 1}
    assert len(log.frames) == 9 and all(isinstance(m, can.Message) for m in log.frames)


def test_too_early_text_in_milliseconds_and_standard_frames_with_an_rc_number(tmp_path):
    b = ValveBridge(SafetyConfig(rc_timeout_s=1.0))
    b.rc_min_interval_s = 0.5
    tx = ValveCodec()
    assert b.on_frame(tx.encode_rc(N4, 0, timestamp=9.5), now=0.0, wall_now=10.0) is not None
    assert b.on_frame(tx.encode_rc(N4, 1, timestamp=9.75), now=0.0, wall_now=10.0) is None
    assert b.codec.last_error == 'too_early: rc frame 250.0 ms after the previous one'
    # a DBC whose RcCommand has a small (but extended) id: an 11-bit frame with that number is not an RC frame
    path = _dbc(tmp_path, 'low.dbc', ('BO_ 2365526401 RcCommand', f'BO_ {0x100 | 1 << 31} RcCommand'))
    path.write_text(path.read_text().replace(' 2365526401 ', f' {0x100 | 1 << 31} '))
    b = ValveBridge(SafetyConfig(), codec=ValveCodec(path))
    msg = can.Message(arbitration_id=0x100, is_extended_id=False, data=bytes(8), timestamp=0.0)
    assert b.on_frame(msg, now=0.0, wall_now=10.0) is None and b.codec.last_reason == 'standard_id'


def _pubs(*ids):
    return lambda: list(ids)


def test_submit_published_names_the_source_and_faults_on_a_problem():
    b = ValveBridge(FAST)
    assert b.submit_published(N4, 0.0, 0.0, None, _pubs('g1'), 1).reason == 'not_armed'
    assert b.safety.counters.commands_received == 1 and b.safety.source is None
    b.arm(0.0)
    assert b.submit_published(N4, 100.0, 0.0, 100.0, _pubs('g1'), 2)  # stamp on its own clock
    assert b.safety.source == 'g1'
    r = b.submit_published(N4, 100.01, 10.0, 100.01, _pubs('g1', 'g2'), 3)
    assert _ev(r) == (False, 'foreign_source') and b.safety.counters.commands_received == 3
    assert b.safety.detail == 'fault: second command source: 2 publishers on the command topic: g1, g2'
    assert not b.clear_fault(9.0)  # the fault carried its time
    b.clear_fault(10.0)
    b.arm(10.0)
    assert b.submit_published(N4, 10.0, 10.0, None, _pubs('g1'), 4)
    assert not b.submit_published(N4, 10.01, 10.01, None, _pubs('g1'), 4)  # the sequence did not increase
    assert b.safety.detail == 'fault: second command source: g1: publication sequence 4 after 4 (a second writer)'
    assert b.safety.counters.commands_received == 5


def test_offline_rc_frames_do_not_touch_the_operator_input():
    b = ValveBridge(SafetyConfig())
    tx = ValveCodec()
    for f in _rc_frames(tx, 0):
        b.on_frame(f, now=0.0)
    assert b.rc.state(0.05).state == RC_FRESH
    for f in _rc_frames(tx, 1):
        assert b.on_frame(f) is not None  # no receipt time: decoded only
    assert b.rc.state(0.05).state == RC_FRESH and b.rc.state(0.05).age_s == pytest.approx(0.05)


def test_rc_drives_the_step_and_other_frames_wait_for_it():
    b = ValveBridge(SafetyConfig(require_consent=True))
    b.safety.arm_on_enable = True
    tx = ValveCodec()
    for k, enable in enumerate((False, True)):
        for f in _rc_frames(tx, k, enable=enable):
            b.on_frame(f, now=0.01 * k)
    assert b.safety.state == STATE_ARMED
    assert b.step(0.02).tick.state == STATE_ARMED  # the fresh RC goes on holding consent
    st = b.status(0.02)
    assert st.rc == RcState(RC_FRESH, True, False, pytest.approx(0.01), N4)
    # the RC falls silent: a frame of another kind changes nothing, the next step disarms
    assert b.on_frame(tx.encode_heartbeat(1, 0), now=0.5) is not None
    assert b.safety.state == STATE_ARMED
    assert b.step(0.5).tick.state == STATE_DISARMED and b.status(0.5).consent_losses == 1


def test_status_carries_every_field():
    b = ValveBridge(SafetyConfig(require_consent=True))
    b.safety.arm_on_enable = True
    tx = ValveCodec()
    for k, enable in enumerate((False, True)):
        for f in _rc_frames(tx, k, enable=enable):
            b.on_frame(f, now=0.01 * k)
    b.submit(N4, 0.01, 0.01, source='gid-1')
    assert b.arm(0.015).reason == 'already armed'
    st = b.status(0.02)
    assert st.source == 'gid-1' and st.state == STATE_ARMED and st.detail == 'armed'
    for f in _rc_frames(tx, 2, levers=(N + 3000, N, N, N)):
        b.on_frame(f, now=0.03)  # takeover
    b.arm(0.031)  # refused: no new press
    b.on_frame(tx.encode_valve(N4, 0), now=0.032)
    b.on_frame(can.Message(arbitration_id=0x1ABC, data=bytes(8)), now=0.033)
    b.receive_error('recv failed: OSError', 0.034)
    b.receive_error('recv failed again', 0.035)
    st = b.status(0.04)
    assert st.takeovers == 1 and st.arms_refused == 1 and st.receive_errors == 2 and st.foreign_valve_frames == 1
    assert st.rc_frames_decoded == 3 and st.frames_rejected == {'unknown_id': 1}
    assert st.last_error == 'recv failed again' and st.detail == 'fault: recv failed again'
    assert st.source == '' and st.rc.state == RC_FRESH and st.rc.levers == (N + 3000, N, N, N)
    assert not b.clear_fault(0.0345)  # receive_error carried its time
    b.clear_fault(0.05)
    for f in _rc_frames(tx, 3, enable=False):
        b.on_frame(f, now=0.06)
    assert b.status(0.06).consent_losses == 0


def test_a_frame_that_breaks_the_decoder_reports_and_times_the_fault(monkeypatch):
    b = ValveBridge(FAST)

    def broken(msg):
        raise ZeroDivisionError('boom')

    monkeypatch.setattr(b.codec, 'decode', broken)
    assert b.on_frame(ValveCodec().encode_valve(N4, 0), now=5.0) is None
    assert b.last_error == 'decoding a received frame failed: ZeroDivisionError: boom' and b.receive_errors == 1
    assert b.safety.detail == 'fault: decoding a received frame failed: ZeroDivisionError: boom'
    assert not b.clear_fault(4.0)
