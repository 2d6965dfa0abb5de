"""CAN codec of the valve bridge: DBC layout, round trips through a python-can virtual bus, rejects."""

from __future__ import annotations

import itertools
import math
import uuid

import can
import numpy as np
import pytest

from exact.bridge.codec import (
    COUNTER_MODULO,
    EncodeError,
    FrameError,
    Heartbeat,
    ValveCodec,
    ValveFrame,
    crc4_interlaken,
    default_dbc_path,
)
from exact.constants import JOINT_NAMES, NEUTRAL

BOUNDARIES = (0, 1, 8189, 8190, 8191, 16379, 16380)
PC_SA, RC_SA = 0x80, 0x81


@pytest.fixture(scope='module')
def codec() -> ValveCodec:
    return ValveCodec()


@pytest.fixture()
def buses():
    channel = f'codec-{uuid.uuid4().hex}'
    tx = can.Bus(interface='virtual', channel=channel)
    rx = can.Bus(interface='virtual', channel=channel)
    yield tx, rx
    tx.shutdown()
    rx.shutdown()


def _j1939(frame_id: int) -> tuple[int, int, int]:
    """(priority, PGN, source address) of a 29-bit id."""
    return frame_id >> 26, (frame_id >> 8) & 0x3FFFF, frame_id & 0xFF


def test_crc4_interlaken_check_value():
    assert crc4_interlaken(b'123456789') == 0xB  # catalogue check value of CRC-4/INTERLAKEN
    assert crc4_interlaken(b'') == 0x0


def test_dbc_layout_is_j1939_proprietary(codec):
    assert default_dbc_path().is_file()
    for lay, sa in ((codec.valve, PC_SA), (codec.rc, RC_SA), (codec.heartbeat, PC_SA)):
        assert lay.message.is_extended_frame and lay.length == 8
        prio, pgn, addr = _j1939(lay.frame_id)
        assert 0xFF00 <= pgn <= 0xFFFF and addr == sa, lay.name
    assert _j1939(codec.valve.frame_id)[0] == 3 and _j1939(codec.heartbeat.frame_id)[0] == 6
    assert len({codec.valve.frame_id, codec.rc.frame_id, codec.heartbeat.frame_id}) == 3
    sig = {s.name: s for s in codec.valve.message.signals}
    for j in JOINT_NAMES:
        assert sig[j].length == 14 and sig[j].minimum == 0 and sig[j].maximum == 16380
    assert (sig['counter'].start, sig['counter'].length) == (56, 4)
    assert (sig['checksum'].start, sig['checksum'].length) == (60, 4)


def test_round_trip_boundaries_through_virtual_bus(codec, buses):
    tx, rx = buses
    rx_codec = ValveCodec(check_counter=False)
    cases = [tuple(b if i == j else NEUTRAL for i in range(4)) for j in range(4) for b in BOUNDARIES]
    cases += [(b,) * 4 for b in BOUNDARIES]
    cases += list(itertools.product((0, 8190, 16380), repeat=4))
    for n, values in enumerate(cases):
        for encode, kind in ((codec.encode_valve, 'valve'), (codec.encode_rc, 'rc')):
            msg = encode(values, n % COUNTER_MODULO, timestamp=float(n))
            assert msg.is_extended_id and msg.dlc == 8
            tx.send(msg)
            got = rx.recv(timeout=1.0)
            assert got is not None
            frame = rx_codec.decode(got)
            assert isinstance(frame, ValveFrame), rx_codec.last_error
            assert frame.kind == kind and frame.values == values and frame.counter == n % COUNTER_MODULO
            assert frame.as_array().dtype == np.uint16
    assert not rx_codec.rejected


def test_counter_wraps_and_repeats_are_refused(codec, buses):
    tx, rx = buses
    rx_codec = ValveCodec()
    counters = [i % COUNTER_MODULO for i in range(40)]  # wraps 15 -> 0 twice
    for c in counters:
        tx.send(codec.encode_valve((8190, 100, 16380, 8191), c))
        assert rx_codec.decode(rx.recv(timeout=1.0)) is not None
    assert rx_codec.decoded['valve'] == 40 and sum(rx_codec.counter_skips.values()) == 0
    # the same counter again: a frozen sender
    tx.send(codec.encode_valve((8190, 100, 16380, 8191), counters[-1]))
    assert rx_codec.decode(rx.recv(timeout=1.0)) is None
    assert rx_codec.rejected['counter_repeat'] == 1 and 'repeated' in rx_codec.last_error
    # a jump is accepted but counted
    assert rx_codec.decode(codec.encode_valve(NEUTRAL_4 := (NEUTRAL,) * 4, (counters[-1] + 5) % 16)) is not None
    assert rx_codec.counter_skips['valve'] == 1
    rx_codec.reset_counters()
    assert rx_codec.decode(codec.encode_valve(NEUTRAL_4, 3)) is not None


def test_heartbeat_round_trip(codec):
    rx = ValveCodec()
    for counter, (state, age, want) in enumerate(
        [(0, None, None), (1, 0.0, 0.0), (2, 0.123, 0.12), (3, 2.54, 2.54), (4, 2.55, None), (1, math.inf, None),
         (5, 0.05, 0.05)]
    ):
        frame = rx.decode(codec.encode_heartbeat(state, counter, age))
        assert isinstance(frame, Heartbeat) and frame.state == state and frame.counter == counter
        assert (frame.command_age is None) if want is None else frame.command_age == pytest.approx(want)
    with pytest.raises(EncodeError, match='state'):
        codec.encode_heartbeat(6, 0)  # states 0..5 (5 = OPERATOR)
    with pytest.raises(EncodeError, match='negative'):
        codec.encode_heartbeat(1, 0, -0.1)


def test_every_single_bit_error_is_detected(codec):
    rx = ValveCodec(check_counter=False)
    good = codec.encode_valve((1, 8190, 16379, 12345), 7)
    for bit in range(64):
        data = bytearray(good.data)
        data[bit // 8] ^= 1 << (bit % 8)
        bad = can.Message(arbitration_id=good.arbitration_id, is_extended_id=True, data=bytes(data))
        assert rx.decode(bad) is None
        assert rx.last_reason == 'checksum', (bit, rx.last_error)
    assert rx.rejected['checksum'] == 64 and not rx.decoded


def test_random_corruption_never_yields_a_command_it_did_not_carry(codec):
    """A 4-bit CRC lets ~1/16 of random payloads through: those must still be in range (never 16381..3)."""
    rng = np.random.default_rng(7)
    rx = ValveCodec(check_counter=False)
    n = 4000
    passed = 0
    for payload in rng.integers(0, 256, (n, 8), dtype=np.uint8):
        frame = rx.decode(can.Message(arbitration_id=codec.valve.frame_id, is_extended_id=True, data=bytes(payload)))
        if frame is not None:
            passed += 1
            assert all(0 <= v <= 16380 for v in frame.values)
    assert rx.rejected['checksum'] + rx.rejected['out_of_range'] + passed == n
    assert passed / n < 1 / 16 + 0.015  # detection >= 92%; the bus CRC-15 carries the line-error burden
    assert rx.rejected['checksum'] > 0.9 * n


def test_valid_crc_but_out_of_range_value_is_refused(codec):
    lay = codec.valve
    raw = 16383 | (NEUTRAL << 14) | (NEUTRAL << 28) | (NEUTRAL << 42) | (5 << 56)  # swing raw 16383
    payload = raw.to_bytes(8, 'little')
    crc = crc4_interlaken(payload + lay.id_bytes)
    data = (raw | crc << 60).to_bytes(8, 'little')
    rx = ValveCodec()
    with pytest.raises(FrameError) as err:
        rx.check(can.Message(arbitration_id=lay.frame_id, is_extended_id=True, data=data))
    assert err.value.reason == 'out_of_range' and 'swing' in err.value.detail


def test_wrong_ids_and_frame_types_are_ignored(codec):
    rx = ValveCodec()
    good = codec.encode_valve((8190, 8190, 8190, 8190), 1)
    cases = {
        'unknown_id': can.Message(arbitration_id=0x18FEF100, is_extended_id=True, data=good.data),
        'standard_id': can.Message(arbitration_id=0x123, is_extended_id=False, data=good.data),
        'remote_frame': can.Message(arbitration_id=good.arbitration_id, is_extended_id=True, is_remote_frame=True,
                                    dlc=8),
        'error_frame': can.Message(arbitration_id=0, is_error_frame=True),
        'bad_dlc': can.Message(arbitration_id=good.arbitration_id, is_extended_id=True, data=good.data[:7]),
        # a valve payload under the RC id: the identifier is part of the CRC
        'checksum': can.Message(arbitration_id=codec.rc.frame_id, is_extended_id=True, data=good.data),
    }
    for reason, msg in cases.items():
        assert rx.decode(msg) is None, reason
        assert rx.last_reason == reason, (reason, rx.last_error)
    assert sum(rx.rejected.values()) == len(cases) and not rx.decoded
    assert rx.kind_of(good.arbitration_id) == 'valve' and rx.kind_of(0x123) is None


@pytest.mark.parametrize(
    'values, match',
    [
        ((-1, 8190, 8190, 8190), 'swing: -1 outside'),
        ((8190, 16381, 8190, 8190), 'boom: 16381 outside'),
        ((8190, 8190, 8190.5, 8190), 'stick: expected an integer'),
        ((8190, 8190, 8190, math.nan), 'bucket: expected an integer'),
        ((math.inf, 8190, 8190, 8190), 'swing: expected an integer'),
        ((True, 8190, 8190, 8190), 'swing: expected an integer'),
        ((8190, 8190, 8190), 'expected 4 valve values'),
        ((8190,) * 5, 'expected 4 valve values'),
        (8190, 'expected 4 valve values'),
        ((8190, 8190, 8190, 10**6), 'bucket'),
    ],
)
def test_encode_out_of_range_raises(codec, values, match):
    with pytest.raises(EncodeError, match=match):
        codec.encode_valve(values, 0)


def test_encode_counter_and_number_types(codec):
    for bad in (16, -1, 1.0, True):
        with pytest.raises(EncodeError, match='counter'):
            codec.encode_valve((8190,) * 4, bad)
    a = codec.encode_valve(np.array([0, 8190, 16380, 1], dtype=np.uint16), np.int64(15))
    b = codec.encode_valve([0.0, 8190.0, 16380.0, 1.0], 15)  # integral floats are exact counts
    assert a.data == b.data


def test_missing_or_broken_dbc_names_the_file(tmp_path):
    with pytest.raises(ValueError, match='nope.dbc'):
        ValveCodec(tmp_path / 'nope.dbc')
    broken = tmp_path / 'broken.dbc'
    broken.write_text('VERSION ""\nBU_: A\nBO_ 2365526144 Other: 8 A\n SG_ x : 0|8@1+ (1,0) [0|255] "" A\n')
    with pytest.raises(ValueError, match='broken.dbc.*ValveCommand'):
        ValveCodec(broken)
