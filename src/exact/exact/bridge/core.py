"""The valve bridge without ROS: safety state machine + codec + bus I/O bookkeeping.

``ValveBridge`` is everything the ``can_bridge`` lifecycle node needs, so the node only converts
messages and wires timers: call ``submit`` from the ValveCommand subscription, ``step`` from the
control timer (it feeds the operator's RC input to the safety logic, ticks it, encodes the frame with a
rolling counter and sends it), ``on_frame`` for every received frame (RC frames come back decoded and
update the operator's input at once), ``heartbeat`` from a slower timer, ``send_neutral`` on
deactivate/shutdown and ``status`` for BridgeStatus.

No exception leaves ``step``, ``heartbeat``, ``on_frame`` or ``send_neutral``: an error on the bus path
(whatever its type) is counted, faults the bridge and the output goes to neutral.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

from exact.bridge.canlog import FrameLogger
from exact.bridge.codec import COUNTER_MODULO, Heartbeat, RcStatus, ValveCodec, ValveFrame
from exact.bridge.rc import RcMonitor, RcState
from exact.bridge.safety import (
    _NEUTRAL_ARRAY,
    NEUTRAL4,
    STATE_ARMED,
    STATE_FAULT,
    STATE_WATCHDOG_NEUTRAL,
    EventResult,
    SafetyConfig,
    SafetyStateMachine,
    TickResult,
)

_RC_KINDS = ('rc', 'rc_status')


@dataclass(frozen=True)
class BridgeStep:
    """Result of one ``ValveBridge.step``.

    Attributes:
        tick: what the safety logic produced and changed.
        message: the encoded ``ValveCommand`` frame.
        sent: the frame was handed to the bus without error (False without a bus or on a send error).
        error: text of the send error, '' when none.
    """

    tick: TickResult
    message: can.Message
    sent: bool
    error: str = ''


@dataclass(frozen=True)
class BridgeStatusData:
    """Fields of exact_msgs/BridgeStatus (same names) plus extra diagnostics."""

    state: int
    detail: str
    last_command_age: float  # [s], -1 when none yet
    last_sent: tuple[int, int, int, int]  # [counts]
    frames_sent: int
    commands_received: int
    commands_clamped: int
    commands_rejected: int
    watchdog_trips: int
    rc_frames_decoded: int
    rejected_by_reason: dict[str, int] = field(default_factory=dict)
    frames_rejected: dict[str, int] = field(default_factory=dict)
    send_errors: int = 0
    foreign_valve_frames: int = 0
    receive_errors: int = 0
    rc: RcState | None = None
    takeovers: int = 0
    consent_losses: int = 0
    arms_refused: int = 0
    source: str = ''  # the locked command source ('' = none)
    last_error: str = ''


class CommandSources:
    """Names the source of each command from what rclpy gives a subscriber.

    Jazzy's message info carries no publisher GID, so a command's source is the only publisher on the topic
    (its endpoint GID from the graph) and the publication sequence numbers of that publisher must increase:
    several publishers, or a sequence number that does not increase (a second writer the graph does not show
    yet), name a source that differs from the locked one, and the bridge faults.
    """

    def __init__(self) -> None:
        self._gid: str | None = None
        self._seq: int | None = None

    def identify(self, publishers: Iterable[str], sequence: int | None) -> tuple[str | None, str]:
        """``(source, problem)`` of one command: ``source`` the only publisher's id (``None`` while the graph
        shows none yet); ``problem`` non-empty when the command cannot come from one source alone (several
        publishers on the topic, or a publication sequence number that does not increase)."""
        pubs = sorted(set(publishers))
        if not pubs:
            return None, ''
        if len(pubs) > 1:
            return None, f'{len(pubs)} publishers on the command topic: {", ".join(pubs)}'
        gid = pubs[0]
        if gid != self._gid:
            self._gid, self._seq = gid, None
        if sequence is not None:
            if self._seq is not None and sequence <= self._seq:
                return gid, f'{gid}: publication sequence {sequence} after {self._seq} (a second writer)'
            self._seq = sequence
        return gid, ''


class ValveBridge:
    """Safety logic and CAN frames of the valve bridge (no clocks, no ROS; ``now`` [s] passed in).

    Args:
        config: safety envelope and timing.
        codec: frame codec; default: the repository DBC.
        dbc_path: DBC file for the default codec (ignored when ``codec`` is given).
        logger: optional ``FrameLogger``; every sent and received frame is written to it.
        send_timeout_s: timeout of ``bus.send`` [s].
    """

    def __init__(
        self,
        config: SafetyConfig | None = None,
        codec: ValveCodec | None = None,
        dbc_path: str | Path | None = None,
        logger: FrameLogger | None = None,
        send_timeout_s: float = 0.005,
    ) -> None:
        self.safety = SafetyStateMachine(config)
        self.codec = codec if codec is not None else ValveCodec(dbc_path)
        self.logger = logger
        self.send_timeout_s = send_timeout_s
        self.frames_sent = 0
        self.send_errors = 0
        self.rc_frames_decoded = 0
        #: ValveCommand frames with OUR identifier received from the bus: a second sender (address clash).
        self.foreign_valve_frames = 0
        self.receive_errors = 0
        self.last_error = ''  # text of the last error on the bus path
        self.rc = RcMonitor(self.safety.config.rc_timeout_s)
        #: RC frames of one id closer than this are refused (``too_early``): the RC sends every 20 ms, so a
        #: second sender (a replay beside the live RC) shows up as frames at twice the rate [s].
        self.rc_min_interval_s = 0.01
        self._rc_last_ts: dict[int, float] = {}
        self.sources = CommandSources()
        self.last_sent: tuple[int, int, int, int] = NEUTRAL4
        self._tx_counter = 0
        self._hb_counter = 0

    @property
    def config(self) -> SafetyConfig:
        return self.safety.config

    # ------------------------------------------------------------------ commands and events
    def submit(self, values: Any, stamp: float, now: float, stamp_now: float | None = None,
               source: Any = None) -> EventResult:
        """A received valve command (see ``SafetyStateMachine.submit``)."""
        return self.safety.submit(values, stamp, now, stamp_now, source)

    def submit_published(self, values: Any, stamp: float, now: float, stamp_now: float | None,
                         publishers: Callable[[], Iterable[str]], sequence: int | None) -> EventResult:
        """A command from a topic: while armed its source is named by ``CommandSources`` (``publishers()``: the
        ids of the publishers on the topic now); several publishers or a broken sequence fault the bridge."""
        source = None
        if self.safety.state in (STATE_ARMED, STATE_WATCHDOG_NEUTRAL):
            source, problem = self.sources.identify(publishers(), sequence)
            if problem:
                self.safety.counters.commands_received += 1
                return self.safety.foreign_source(problem, now)
        return self.safety.submit(values, stamp, now, stamp_now, source)

    def arm(self, now: float) -> EventResult:
        return self.safety.arm(now)

    def disarm(self, now: float | None = None) -> EventResult:
        return self.safety.disarm(now)

    def estop(self, now: float | None = None) -> EventResult:
        return self.safety.estop(now)

    def reset_estop(self, now: float) -> EventResult:
        return self.safety.reset_estop(now)

    def fault(self, reason: str, now: float | None = None) -> EventResult:
        return self.safety.fault(reason, now)

    def clear_fault(self, now: float) -> EventResult:
        return self.safety.clear_fault(now)

    # ------------------------------------------------------------------ bus output
    def _next_counter(self) -> int:
        c = self._tx_counter
        self._tx_counter = (c + 1) % COUNTER_MODULO
        return c

    def _log(self, msg: can.Message) -> None:
        if self.logger is None:
            return
        try:
            self.logger.log(msg)
        except Exception as exc:  # noqa: BLE001 - a full disk must not stop the valve path
            self.last_error = f'bus log write failed: {exc!r}'

    def _send(self, bus: can.BusABC | None, msg: can.Message) -> tuple[bool, str]:
        self._log(msg)
        if bus is None:
            return False, ''
        try:
            bus.send(msg, timeout=self.send_timeout_s)
        except Exception as exc:  # noqa: BLE001 - any driver error (CanError, OSError, ...) is a bus fault
            self.send_errors += 1
            self.last_error = f'CAN send failed: {type(exc).__name__}: {exc}'
            return False, self.last_error
        self.frames_sent += 1
        return True, ''

    def step(self, now: float, bus: can.BusABC | None = None) -> BridgeStep:
        """One control cycle: the operator's input, the safety tick, the frame encoded and sent on ``bus``.

        A send error faults the bridge (neutral from the next cycle; ``clear_fault`` to recover). An error
        inside the logic faults it too and sends neutral at once.
        """
        try:
            self.safety.observe_operator(self.rc.view(now), now)
            tick = self.safety.tick(now)
            msg = self.codec.encode_valve(self.safety.output, self._next_counter(), timestamp=now)
        except Exception as exc:  # noqa: BLE001 - never leave the valves on a stale command
            self.last_error = f'internal error: {type(exc).__name__}: {exc}'
            self.safety.fault(self.last_error)
            tick = TickResult(_NEUTRAL_ARRAY, STATE_FAULT, False, False, False, 'fault', True)
            msg = self.neutral_message(now)
            sent, _ = self._send(bus, msg)
            if sent:
                self.last_sent = NEUTRAL4
            return BridgeStep(tick, msg, sent, self.last_error)
        sent, error = self._send(bus, msg)
        if error:
            self.safety.fault(error, now)
        if sent or bus is None:
            self.last_sent = self.safety.output
        return BridgeStep(tick, msg, sent, error)

    def neutral_message(self, now: float = 0.0) -> can.Message:
        """A neutral ``ValveCommand`` frame with the next counter (does not change the safety state)."""
        return self.codec.encode_valve(NEUTRAL4, self._next_counter(), timestamp=now)

    def send_neutral(self, bus: can.BusABC | None, now: float = 0.0) -> bool:
        """Disarm and send one neutral frame at once (on deactivate, shutdown, e-stop); True if sent."""
        self.safety.disarm(None)
        sent, _ = self._send(bus, self.neutral_message(now))
        if sent:
            self.last_sent = NEUTRAL4
        return sent

    def heartbeat(self, now: float, bus: can.BusABC | None = None) -> can.Message:
        """Encode (and send, if ``bus`` is given) a ``BridgeHeartbeat`` with the current state."""
        age = self.safety.last_command_age(now)
        c = self._hb_counter
        self._hb_counter = (c + 1) % COUNTER_MODULO
        msg = self.codec.encode_heartbeat(self.safety.state, c, None if age < 0 else age, timestamp=now)
        if bus is not None:
            self._log(msg)
            try:
                bus.send(msg, timeout=self.send_timeout_s)
            except Exception as exc:  # noqa: BLE001 - as in _send: any driver error is a bus fault
                self.send_errors += 1
                self.last_error = f'CAN send failed (heartbeat): {type(exc).__name__}: {exc}'
                self.safety.fault(self.last_error, now)
        return msg

    # ------------------------------------------------------------------ bus input
    def on_frame(self, msg: can.Message, now: float | None = None,
                 wall_now: float | None = None) -> ValveFrame | Heartbeat | RcStatus | None:
        """A frame received from the bus: decoded (RC frames to republish) or ``None`` (reason counted).

        Args:
            msg: the frame.
            now: steady time of receipt [s]; with it, a checked RC frame updates the operator's input at once
                (a takeover does not wait for the next tick).
            wall_now: the clock of ``msg.timestamp`` (python-can: wall time) [s]; with it (the live receive
                path), the timing checks apply: RC frames whose timestamp is further than ``rc_timeout_s`` from it
                are refused (``stale_frame``), and so are RC frames less than ``rc_min_interval_s`` after the
                previous accepted one of that id (``too_early``). Without it (offline decoding) neither applies.
        """
        self._log(msg)
        try:
            kind = self.codec.kind_of(msg.arbitration_id) if msg.is_extended_id else None
            stale = wall_now is not None and not abs(wall_now - float(msg.timestamp)) <= self.rc.timeout_s
            if kind in _RC_KINDS and stale:
                self.codec.rejected['stale_frame'] += 1
                self.codec.last_reason = 'stale_frame'
                self.codec.last_error = f'stale_frame: {kind} frame stamped {wall_now - float(msg.timestamp):.3f} s ago'
                return None
            if kind in _RC_KINDS and wall_now is not None:
                ts, last = float(msg.timestamp), self._rc_last_ts.get(msg.arbitration_id)
                if last is not None and 0.0 <= ts - last < self.rc_min_interval_s:
                    self.codec.rejected['too_early'] += 1
                    self.codec.last_reason = 'too_early'
                    self.codec.last_error = f'too_early: {kind} frame {1e3 * (ts - last):.1f} ms after the previous one'
                    return None
            frame = self.codec.decode(msg)
            if frame is not None and kind in _RC_KINDS:
                self._rc_last_ts[msg.arbitration_id] = float(msg.timestamp)
            if isinstance(frame, ValveFrame):
                if frame.kind == 'rc':
                    self.rc_frames_decoded += 1
                else:
                    self.foreign_valve_frames += 1
            if isinstance(frame, (ValveFrame, RcStatus)) and frame.kind in _RC_KINDS and now is not None:
                self.rc.on_frame(frame, now)
                self.safety.observe_operator(self.rc.view(now), now)
            return frame
        except Exception as exc:  # noqa: BLE001 - a frame that breaks the decoder is a fault, not a crash
            self.receive_error(f'decoding a received frame failed: {type(exc).__name__}: {exc}', now)
            return None

    def receive_error(self, text: str, now: float | None = None) -> None:
        """An error while receiving (the bus's ``recv`` raised, ...): counted, FAULT (neutral)."""
        self.receive_errors += 1
        self.last_error = text
        self.safety.fault(text, now)

    # ------------------------------------------------------------------ status
    def status(self, now: float) -> BridgeStatusData:
        """Snapshot for BridgeStatus at ``now`` [s]."""
        c = self.safety.counters
        return BridgeStatusData(
            state=self.safety.state,
            detail=self.safety.detail,
            last_command_age=self.safety.last_command_age(now),
            last_sent=self.last_sent,
            frames_sent=self.frames_sent,
            commands_received=c.commands_received,
            commands_clamped=c.commands_clamped,
            commands_rejected=c.commands_rejected,
            watchdog_trips=c.watchdog_trips,
            rc_frames_decoded=self.rc_frames_decoded,
            rejected_by_reason=dict(c.rejected_by_reason),
            frames_rejected=dict(self.codec.rejected),
            send_errors=self.send_errors,
            foreign_valve_frames=self.foreign_valve_frames,
            receive_errors=self.receive_errors,
            rc=self.rc.state(now),
            takeovers=c.takeovers,
            consent_losses=c.consent_losses,
            arms_refused=c.arms_refused,
            source='' if self.safety.source is None else str(self.safety.source),
            last_error=self.last_error,
        )
