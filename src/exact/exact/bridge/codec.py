"""CAN codec of the valve bridge: DBC-driven encoding and checked decoding of the excavator frames.

The frame layouts live in ``params/can/exact_excavator.dbc`` (loaded with cantools); this module adds
what a DBC cannot express: the end-to-end protection of every frame, a 4-bit rolling counter and a
4-bit CRC in byte 7, and the checks a receiver must make before trusting a frame.

Layout decision: the four valve signals are 14 bits wide (16380 < 2**14), so a complete command, its
counter and its CRC fit into ONE 8-byte classic-CAN frame. Splitting a command over two frames (16-bit
signals plus a second frame for counter/CRC) would let a receiver combine halves of different
commands; a 4-bit CRC is weaker than an 8-bit one (a random corruption escapes with p = 1/16), but the
bus CRC-15 already protects against line errors, the CRC here targets software/gateway faults and
misrouted frames (the identifier is part of it), and a corrupted frame must also pass the range check
(raw 16381..16383 are invalid) and the counter check.

CRC: CRC-4/INTERLAKEN (polynomial x^4 + x + 1, init 0xF, not reflected, xorout 0xF; check value of
``b'123456789'`` is 0xB) over the 8 payload bytes with the checksum nibble zeroed, followed by the
29-bit identifier as 4 little-endian bytes (the AUTOSAR E2E "data id" idea).
"""

from __future__ import annotations

import math
import numbers
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import cantools
import numpy as np

from exact.constants import JOINT_NAMES, VALVE_MAX, VALVE_MIN
from exact.resources import params_path

#: DBC of the excavator inside the params/ folder.
DBC_FILE = 'can/exact_excavator.dbc'


def default_dbc_path() -> Path:
    """The shipped DBC in the params/ folder :func:`exact.resources.params_dir` finds ($EXACT_ROOT, this
    checkout, or the installed ``share/exact_ros/params``)."""
    return params_path(DBC_FILE)

#: DBC message names the codec needs.
VALVE_MESSAGE = 'ValveCommand'
RC_MESSAGE = 'RcCommand'
RC_STATUS_MESSAGE = 'RcStatus'
HEARTBEAT_MESSAGE = 'BridgeHeartbeat'
#: Signal names every protected message carries.
COUNTER_SIGNAL = 'counter'
CHECKSUM_SIGNAL = 'checksum'
#: Signal whose raw value must be 0 (unused bits of a frame).
RESERVED_SIGNAL = 'reserved'
#: Counter modulus (4-bit rolling counter).
COUNTER_MODULO = 16
#: Raw ``command_age`` meaning "no command / older than the field can hold" [0.01 s].
COMMAND_AGE_NONE_RAW = 255

#: Reasons a received frame is refused (keys of ``ValveCodec.rejected``).
REJECT_REASONS: tuple[str, ...] = (
    'unknown_id',  # extended id not in the DBC (ignored, counted)
    'standard_id',  # 11-bit frame: nothing of ours uses them
    'remote_frame',
    'error_frame',
    'bad_dlc',  # data length differs from the DBC
    'checksum',  # CRC mismatch
    'out_of_range',  # a signal outside its DBC range (e.g. valve raw 16381..16383)
    'counter_repeat',  # same counter as the previous frame of that id: frozen sender
    'counter_backwards',  # counter 8..15 steps behind the previous one (modulo 16): a replay or a second sender
    'stale_frame',  # timestamp older than the receiver's limit (checked by the caller: ValveBridge.on_frame)
    'too_early',  # RC frame less than half its cycle after the previous one of that id: a second sender
)


def _make_crc4_table() -> tuple[int, ...]:
    # Register kept in the high nibble of a byte, polynomial 0x3 shifted to 0x30.
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = ((c << 1) ^ 0x30) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        table.append(c)
    return tuple(table)


_CRC4_TABLE = _make_crc4_table()


def crc4_interlaken(data: bytes | bytearray) -> int:
    """CRC-4/INTERLAKEN of ``data`` (poly 0x3, init 0xF, xorout 0xF, MSB first) [0..15]."""
    reg = 0xF0
    for byte in data:
        reg = _CRC4_TABLE[reg ^ byte]
    return ((reg >> 4) ^ 0xF) & 0xF


class EncodeError(ValueError):
    """A value given to the encoder is not representable; the message names the signal."""


class FrameError(ValueError):
    """A received frame failed a check; ``reason`` is one of ``REJECT_REASONS``."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f'{reason}: {detail}')
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class ValveFrame:
    """A decoded valve command frame (autonomy PC ``ValveCommand`` or operator ``RcCommand``).

    Attributes:
        kind: ``'valve'`` (from the autonomy PC) or ``'rc'`` (from the remote-control receiver).
        values: set-points in ``JOINT_NAMES`` order [counts], each in 0..16380.
        counter: rolling counter of the frame [0..15].
        timestamp: the frame's timestamp (python-can ``Message.timestamp``) [s].
        arbitration_id: 29-bit identifier.
    """

    kind: str
    values: tuple[int, int, int, int]
    counter: int
    timestamp: float
    arbitration_id: int

    def as_array(self) -> np.ndarray:
        """Values as a ``(4,)`` uint16 array [counts]."""
        return np.array(self.values, dtype=np.uint16)


@dataclass(frozen=True)
class Heartbeat:
    """A decoded ``BridgeHeartbeat`` frame.

    Attributes:
        state: bridge state (``STATE_*`` of ``exact.bridge.safety``).
        command_age: age of the last accepted command [s]; ``None`` when none or >= 2.55 s.
        counter: rolling counter [0..15].
        timestamp: the frame's timestamp [s].
        arbitration_id: 29-bit identifier.
    """

    state: int
    command_age: float | None
    counter: int
    timestamp: float
    arbitration_id: int


@dataclass(frozen=True)
class RcStatus:
    """A decoded ``RcStatus`` frame of the operator's remote control.

    Attributes:
        enable: the autonomy enable (dead-man) switch is held.
        estop: the emergency-stop button is pressed.
        counter: rolling counter [0..15].
        timestamp: the frame's timestamp [s].
        arbitration_id: 29-bit identifier.
    """

    enable: bool
    estop: bool
    counter: int
    timestamp: float
    arbitration_id: int
    kind: str = 'rc_status'


@dataclass(frozen=True)
class _Layout:
    name: str
    frame_id: int
    length: int
    message: Any  # cantools Message
    checksum_shift: int
    id_bytes: bytes
    ranges: tuple[tuple[str, int, int], ...]  # (signal, raw min, raw max)


def _layout(db: Any, name: str, path: Path) -> _Layout:
    try:
        message = db.get_message_by_name(name)
    except KeyError as exc:
        raise ValueError(f'{path}: DBC has no message {name!r}') from exc
    if not message.is_extended_frame:
        raise ValueError(f'{path}: message {name} must use a 29-bit extended identifier')
    signals = {s.name: s for s in message.signals}
    shifts = {}
    for sig_name in (COUNTER_SIGNAL, CHECKSUM_SIGNAL):
        sig = signals.get(sig_name)
        if sig is None or sig.length != 4 or sig.byte_order != 'little_endian' or sig.is_signed:
            raise ValueError(f'{path}: message {name} needs an unsigned little-endian 4-bit signal {sig_name!r}')
        shifts[sig_name] = sig.start
    ranges = []
    for sig in message.signals:
        if sig.byte_order != 'little_endian':
            raise ValueError(f'{path}: {name}.{sig.name}: only little-endian (Intel) signals are supported')
        lo = 0 if sig.minimum is None else round((sig.minimum - sig.offset) / sig.scale)
        hi = (1 << sig.length) - 1 if sig.maximum is None else round((sig.maximum - sig.offset) / sig.scale)
        ranges.append((sig.name, lo, hi))
    return _Layout(
        name=name,
        frame_id=message.frame_id,
        length=message.length,
        message=message,
        checksum_shift=shifts[CHECKSUM_SIGNAL],
        id_bytes=message.frame_id.to_bytes(4, 'little'),
        ranges=tuple(ranges),
    )


def _check_valves(values: Any, where: str) -> tuple[int, int, int, int]:
    try:
        items = list(values)
    except TypeError as exc:
        raise EncodeError(f'{where}: expected 4 valve values, got {values!r}') from exc
    if len(items) != len(JOINT_NAMES):
        raise EncodeError(f'{where}: expected {len(JOINT_NAMES)} valve values {JOINT_NAMES}, got {len(items)}')
    out = []
    for name, v in zip(JOINT_NAMES, items):
        if isinstance(v, (bool, np.bool_)):
            raise EncodeError(f'{where}.{name}: expected an integer count, got {v!r}')
        if not isinstance(v, numbers.Integral):
            if isinstance(v, numbers.Real) and math.isfinite(float(v)) and float(v).is_integer():
                v = int(v)
            else:
                raise EncodeError(f'{where}.{name}: expected an integer count, got {v!r}')
        v = int(v)
        if not VALVE_MIN <= v <= VALVE_MAX:
            raise EncodeError(f'{where}.{name}: {v} outside {VALVE_MIN}..{VALVE_MAX} [counts]')
        out.append(v)
    return tuple(out)  # type: ignore[return-value]


def _check_counter(counter: Any, where: str) -> int:
    if isinstance(counter, (bool, np.bool_)) or not isinstance(counter, numbers.Integral):
        raise EncodeError(f'{where}.counter: expected an integer 0..15, got {counter!r}')
    if not 0 <= int(counter) < COUNTER_MODULO:
        raise EncodeError(f'{where}.counter: {counter} outside 0..{COUNTER_MODULO - 1}')
    return int(counter)


class ValveCodec:
    """Encoder/decoder of the excavator frames described by a DBC file.

    Decoding is stateful only for the rolling counter (last counter per identifier) and the reject
    statistics; ``reset_counters()`` forgets the counters (e.g. after reopening the bus).

    Args:
        dbc_path: DBC file; default ``params/can/exact_excavator.dbc``.
        check_counter: refuse a frame whose counter repeats the previous one of the same id.
    """

    def __init__(self, dbc_path: str | Path | None = None, check_counter: bool = True) -> None:
        self.dbc_path = Path(dbc_path) if dbc_path is not None else default_dbc_path()
        try:
            self.db = cantools.database.load_file(str(self.dbc_path), database_format='dbc', strict=True)
        except FileNotFoundError as exc:
            raise ValueError(f'{self.dbc_path}: DBC file not found') from exc
        except Exception as exc:  # cantools raises several parser error types
            raise ValueError(f'{self.dbc_path}: cannot load DBC: {exc}') from exc
        self.check_counter = check_counter
        self.valve = _layout(self.db, VALVE_MESSAGE, self.dbc_path)
        self.rc = _layout(self.db, RC_MESSAGE, self.dbc_path)
        self.heartbeat = _layout(self.db, HEARTBEAT_MESSAGE, self.dbc_path)
        self.rc_status = _layout(self.db, RC_STATUS_MESSAGE, self.dbc_path)
        for lay in (self.valve, self.rc):
            names = [s.name for s in lay.message.signals]
            missing = [j for j in JOINT_NAMES if j not in names]
            if missing:
                raise ValueError(f'{self.dbc_path}: message {lay.name} lacks valve signal(s) {missing}')
        self._by_id = {lay.frame_id: lay for lay in (self.valve, self.rc, self.heartbeat, self.rc_status)}
        self._kind = {self.valve.frame_id: 'valve', self.rc.frame_id: 'rc', self.heartbeat.frame_id: 'heartbeat',
                      self.rc_status.frame_id: 'rc_status'}
        #: Frames decoded, by kind (``'valve'``, ``'rc'``, ``'heartbeat'``).
        self.decoded: Counter[str] = Counter()
        #: Frames refused, by reason (``REJECT_REASONS``).
        self.rejected: Counter[str] = Counter()
        #: Counter-value gaps seen (frames lost between two accepted frames), by kind.
        self.counter_skips: Counter[str] = Counter()
        #: Text of the last refused frame's ``FrameError``, ``None`` if none yet.
        self.last_error: str | None = None
        #: Reason (``REJECT_REASONS``) of the last refused frame, ``None`` if none yet.
        self.last_reason: str | None = None
        self._last_counter: dict[int, int] = {}

    # ------------------------------------------------------------------ encoding
    def _seal(self, lay: _Layout, payload: bytes) -> bytes:
        """Insert the CRC nibble into an encoded payload whose checksum field is zero."""
        crc = crc4_interlaken(payload + lay.id_bytes)
        raw = int.from_bytes(payload, 'little') | (crc << lay.checksum_shift)
        return raw.to_bytes(lay.length, 'little')

    def _encode_valves(self, lay: _Layout, values: Any, counter: Any, timestamp: float) -> can.Message:
        where = lay.name
        vals = _check_valves(values, where)
        cnt = _check_counter(counter, where)
        data = dict(zip(JOINT_NAMES, vals))
        data[COUNTER_SIGNAL] = cnt
        data[CHECKSUM_SIGNAL] = 0
        try:
            payload = lay.message.encode(data, scaling=False, strict=True)
        except cantools.database.EncodeError as exc:  # DBC narrower than 0..16380
            raise EncodeError(f'{where}: {exc}') from exc
        return can.Message(
            timestamp=timestamp,
            arbitration_id=lay.frame_id,
            is_extended_id=True,
            dlc=lay.length,
            data=self._seal(lay, payload),
        )

    def encode_valve(self, values: Any, counter: int, timestamp: float = 0.0) -> can.Message:
        """Encode a ``ValveCommand`` frame of the autonomy PC.

        Args:
            values: 4 integer set-points in ``JOINT_NAMES`` order [counts], each in 0..16380.
            counter: rolling counter [0..15].
            timestamp: stored in the message [s].

        Returns:
            An extended-id python-can message with counter and CRC filled in.

        Raises:
            EncodeError: wrong length, a non-integer, NaN/inf, or a value out of range (never clamped:
                the safety layer guarantees the range before encoding).
        """
        return self._encode_valves(self.valve, values, counter, timestamp)

    def encode_rc(self, values: Any, counter: int, timestamp: float = 0.0) -> can.Message:
        """Encode an ``RcCommand`` frame (what the RC receiver sends; for tests and simulators)."""
        return self._encode_valves(self.rc, values, counter, timestamp)

    def encode_rc_status(self, enable: bool, counter: int, estop: bool = False, timestamp: float = 0.0) -> can.Message:
        """Encode an ``RcStatus`` frame (the RC's autonomy enable and e-stop; for tests and simulators)."""
        lay = self.rc_status
        cnt = _check_counter(counter, lay.name)
        for name, v in (('autonomy_enable', enable), ('estop', estop)):
            if not isinstance(v, (bool, np.bool_)):
                raise EncodeError(f'{lay.name}.{name}: expected true or false, got {v!r}')
        data = {'autonomy_enable': int(enable), 'estop': int(estop), 'reserved': 0, COUNTER_SIGNAL: cnt,
                CHECKSUM_SIGNAL: 0}
        try:
            payload = lay.message.encode(data, scaling=False, strict=True)
        except cantools.database.EncodeError as exc:  # a DBC narrower than what is asked
            raise EncodeError(f'{lay.name}: {exc}') from exc
        return can.Message(timestamp=timestamp, arbitration_id=lay.frame_id, is_extended_id=True, dlc=lay.length,
                           data=self._seal(lay, payload))

    def encode_heartbeat(
        self, state: int, counter: int, command_age: float | None = None, timestamp: float = 0.0
    ) -> can.Message:
        """Encode a ``BridgeHeartbeat`` frame.

        Args:
            state: bridge state (``STATE_*``, 0..4).
            counter: rolling counter [0..15].
            command_age: age of the last accepted command [s], ``None`` when there is none; ages of
                2.55 s or more are sent as "none".
            timestamp: stored in the message [s].
        """
        lay = self.heartbeat
        cnt = _check_counter(counter, lay.name)
        if isinstance(state, bool) or not isinstance(state, numbers.Integral):
            raise EncodeError(f'{lay.name}.state: expected an integer, got {state!r}')
        if command_age is None or not math.isfinite(command_age) or command_age >= 2.55:
            age_raw = COMMAND_AGE_NONE_RAW
        elif command_age < 0:
            raise EncodeError(f'{lay.name}.command_age: negative age {command_age} [s]')
        else:
            age_raw = min(COMMAND_AGE_NONE_RAW - 1, int(round(command_age / 0.01)))
        data = {'state': int(state), 'command_age': age_raw, COUNTER_SIGNAL: cnt, CHECKSUM_SIGNAL: 0}
        try:
            payload = lay.message.encode(data, scaling=False, strict=True)
        except cantools.database.EncodeError as exc:
            raise EncodeError(f'{lay.name}: {exc}') from exc
        return can.Message(
            timestamp=timestamp,
            arbitration_id=lay.frame_id,
            is_extended_id=True,
            dlc=lay.length,
            data=self._seal(lay, payload),
        )

    # ------------------------------------------------------------------ decoding
    def check(self, msg: can.Message) -> ValveFrame | Heartbeat | RcStatus:
        """Decode ``msg`` or raise ``FrameError`` naming why it cannot be trusted.

        Checks, in order: frame type, known extended id, DLC, CRC, every signal within its DBC range,
        counter advancing from the previous accepted frame of that id (if ``check_counter``): the same value
        is refused (``counter_repeat``), 8..15 steps modulo 16 count as backwards (``counter_backwards``: a
        replay or a second sender), 2..7 steps as a gap (accepted, counted in ``counter_skips``).
        Nothing is counted here; ``decode`` counts.
        """
        if msg.is_error_frame:
            raise FrameError('error_frame', 'error frame')
        if msg.is_remote_frame:
            raise FrameError('remote_frame', f'remote frame id 0x{msg.arbitration_id:X}')
        if not msg.is_extended_id:
            raise FrameError('standard_id', f'11-bit id 0x{msg.arbitration_id:X}')
        lay = self._by_id.get(msg.arbitration_id)
        if lay is None:
            raise FrameError('unknown_id', f'id 0x{msg.arbitration_id:08X} not in {self.dbc_path.name}')
        data = bytes(msg.data)
        if len(data) != lay.length:
            raise FrameError('bad_dlc', f'{lay.name}: {len(data)} data bytes, DBC says {lay.length}')
        raw = int.from_bytes(data, 'little')
        got_crc = (raw >> lay.checksum_shift) & 0xF
        zeroed = (raw & ~(0xF << lay.checksum_shift)).to_bytes(lay.length, 'little')
        want_crc = crc4_interlaken(zeroed + lay.id_bytes)
        if got_crc != want_crc:
            raise FrameError('checksum', f'{lay.name}: CRC 0x{got_crc:X}, expected 0x{want_crc:X}')
        fields = lay.message.decode(data, decode_choices=False, scaling=False)
        for name, lo, hi in lay.ranges:
            v = fields[name]
            if not lo <= v <= hi:
                raise FrameError('out_of_range', f'{lay.name}.{name}: raw {v} outside {lo}..{hi}')
        if fields.get(RESERVED_SIGNAL, 0) != 0:  # a DBC range [0|0] means "none", so checked here
            raise FrameError('out_of_range', f'{lay.name}.{RESERVED_SIGNAL}: raw {fields[RESERVED_SIGNAL]} must be 0')
        counter = int(fields[COUNTER_SIGNAL])
        last = self._last_counter.get(lay.frame_id)
        if self.check_counter and last is not None:
            step = (counter - last) % COUNTER_MODULO
            if step == 0:
                raise FrameError('counter_repeat', f'{lay.name}: counter {counter} repeated (frozen sender?)')
            if step >= COUNTER_MODULO // 2:
                raise FrameError('counter_backwards', f'{lay.name}: counter {counter} after {last} '
                                 '(backwards: a replayed frame or a second sender)')
        kind = self._kind[lay.frame_id]
        ts = float(msg.timestamp)
        if kind == 'rc_status':
            return RcStatus(bool(fields['autonomy_enable']), bool(fields['estop']), counter, ts, lay.frame_id)
        if kind == 'heartbeat':
            age_raw = int(fields['command_age'])
            age = None if age_raw >= COMMAND_AGE_NONE_RAW else age_raw * 0.01
            return Heartbeat(int(fields['state']), age, counter, ts, lay.frame_id)
        values = tuple(int(fields[j]) for j in JOINT_NAMES)
        return ValveFrame(kind, values, counter, ts, lay.frame_id)  # type: ignore[arg-type]

    def decode(self, msg: can.Message) -> ValveFrame | Heartbeat | RcStatus | None:
        """Decode ``msg``; ``None`` (reason counted in ``rejected``, text in ``last_error``) if refused.

        A refused frame never yields a command. Frames of ids not in the DBC are counted as
        ``'unknown_id'`` (a shared bus carries other traffic: that is not an error of the frame).
        """
        try:
            frame = self.check(msg)
        except FrameError as exc:
            self.rejected[exc.reason] += 1
            self.last_error = str(exc)
            self.last_reason = exc.reason
            return None
        last = self._last_counter.get(frame.arbitration_id)
        kind = self._kind[frame.arbitration_id]
        if last is not None and frame.counter != (last + 1) % COUNTER_MODULO:
            self.counter_skips[kind] += 1
        self._last_counter[frame.arbitration_id] = frame.counter
        self.decoded[kind] += 1
        return frame

    def reset_counters(self) -> None:
        """Forget the last counter of every id (the next frame of each id is accepted whatever its counter)."""
        self._last_counter.clear()

    def kind_of(self, arbitration_id: int) -> str | None:
        """``'valve'``, ``'rc'``, ``'rc_status'``, ``'heartbeat'`` or ``None`` for an identifier."""
        return self._kind.get(arbitration_id)
