"""The valve bridge without ROS: safety state machine + codec + bus I/O bookkeeping.

``ValveBridge`` is everything the ``can_bridge`` lifecycle node needs, so the node only converts
messages and wires timers: call ``submit`` from the ValveCommand subscription, ``step`` from the
control timer (it ticks the safety logic, encodes the frame with a rolling counter and sends it),
``on_frame`` for every received frame (RC frames come back decoded), ``heartbeat`` from a slower
timer, ``send_neutral`` on deactivate/shutdown and ``status`` for BridgeStatus.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

from exact.bridge.canlog import FrameLogger
from exact.bridge.codec import COUNTER_MODULO, Heartbeat, ValveCodec, ValveFrame
from exact.bridge.safety import NEUTRAL4, EventResult, SafetyConfig, SafetyStateMachine, TickResult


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
        self.last_sent: tuple[int, int, int, int] = NEUTRAL4
        self._tx_counter = 0
        self._hb_counter = 0

    @property
    def config(self) -> SafetyConfig:
        return self.safety.config

    # ------------------------------------------------------------------ commands and events
    def submit(self, values: Any, stamp: float, now: float) -> EventResult:
        """A received valve command (see ``SafetyStateMachine.submit``)."""
        return self.safety.submit(values, stamp, now)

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

    def _send(self, bus: can.BusABC | None, msg: can.Message) -> tuple[bool, str]:
        if self.logger is not None:
            self.logger.log(msg)
        if bus is None:
            return False, ''
        try:
            bus.send(msg, timeout=self.send_timeout_s)
        except can.CanError as exc:
            self.send_errors += 1
            return False, f'CAN send failed: {exc}'
        self.frames_sent += 1
        return True, ''

    def step(self, now: float, bus: can.BusABC | None = None) -> BridgeStep:
        """One control cycle: tick the safety logic, encode the output and send it on ``bus`` (if given).

        A send error faults the bridge (neutral from the next cycle; ``clear_fault`` to recover).
        """
        tick = self.safety.tick(now)
        msg = self.codec.encode_valve(self.safety.output, self._next_counter(), timestamp=now)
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
            if self.logger is not None:
                self.logger.log(msg)
            try:
                bus.send(msg, timeout=self.send_timeout_s)
            except can.CanError:
                self.send_errors += 1
        return msg

    # ------------------------------------------------------------------ bus input
    def on_frame(self, msg: can.Message) -> ValveFrame | Heartbeat | None:
        """A frame received from the bus: decoded (RC frames to republish) or ``None`` (reason counted).

        Received frames never drive the valves: RC frames are the operator's commands for recording.
        """
        if self.logger is not None:
            self.logger.log(msg)
        frame = self.codec.decode(msg)
        if isinstance(frame, ValveFrame):
            if frame.kind == 'rc':
                self.rc_frames_decoded += 1
            else:
                self.foreign_valve_frames += 1
        return frame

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
        )
