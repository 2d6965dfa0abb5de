"""The operator's remote control on the bus: what the bridge believes of it, and a simulated one.

``RcMonitor`` keeps the latest checked ``RcCommand`` (levers) and ``RcStatus`` (autonomy enable, e-stop) frames
with their receipt times on the bridge's steady clock; ``view(now)`` is the ``OperatorInput`` the safety logic
sees, ``None`` unless BOTH frames are fresher than ``timeout_s`` (a silent or half-working remote control is a
released enable). Frame checks (CRC, ranges, counter advancing) are the codec's; the frame-age check is
``ValveBridge.on_frame``'s.

``SimulatedRC`` is the remote control as frames, for the simulated excavator, tests and demos: both frames every
``period_s`` (20 ms, as the DBC's cycle time) with rolling counters; ``levers``, ``enable`` and ``estop`` are
set by its owner.
"""

from __future__ import annotations

from dataclasses import dataclass

import can

from exact.bridge.codec import COUNTER_MODULO, RcStatus, ValveCodec, ValveFrame
from exact.bridge.safety import NEUTRAL4, OperatorInput

#: RC link states (same numbers as exact_msgs/BridgeStatus RC_*).
RC_LOST = 0
RC_FRESH = 1
RC_STATE_NAMES = {RC_LOST: 'LOST', RC_FRESH: 'FRESH'}


@dataclass(frozen=True)
class RcState:
    """The remote control as the bridge sees it at one instant.

    Attributes:
        state: ``RC_FRESH`` when both frames are fresh, else ``RC_LOST``.
        enable: the autonomy enable is held (False when lost).
        estop: the RC e-stop is pressed (False when lost).
        age_s: age of the older of the two frames [s]; -1 when one of them never came.
        levers: the last lever commands [counts] (neutral when none).
    """

    state: int
    enable: bool
    estop: bool
    age_s: float
    levers: tuple[int, int, int, int]


class RcMonitor:
    """Latest checked RC frames and their receipt times (steady clock ``now`` [s])."""

    def __init__(self, timeout_s: float) -> None:
        if not timeout_s > 0:
            raise ValueError(f'rc timeout: {timeout_s} must be > 0 [s]')
        self.timeout_s = float(timeout_s)
        self._levers: tuple[int, int, int, int] = NEUTRAL4
        self._levers_t: float | None = None
        self._status: RcStatus | None = None
        self._status_t: float | None = None

    def on_frame(self, frame: ValveFrame | RcStatus, now: float) -> None:
        """A checked RC frame received at ``now``; other frames are ignored."""
        if isinstance(frame, RcStatus):
            self._status, self._status_t = frame, now
        elif isinstance(frame, ValveFrame) and frame.kind == 'rc':
            self._levers, self._levers_t = frame.values, now

    def _age(self, now: float) -> float:
        if self._levers_t is None or self._status_t is None:
            return -1.0
        return max(0.0, now - min(self._levers_t, self._status_t))

    def view(self, now: float) -> OperatorInput | None:
        """What the operator says now; ``None`` when either frame is missing or older than ``timeout_s``."""
        age = self._age(now)
        if age < 0 or age > self.timeout_s:
            return None
        assert self._status is not None
        return OperatorInput(self._levers, self._status.enable, self._status.estop)

    def state(self, now: float) -> RcState:
        """Snapshot for the status."""
        op = self.view(now)
        if op is None:
            return RcState(RC_LOST, False, False, self._age(now), self._levers)
        return RcState(RC_FRESH, op.enable, op.estop, self._age(now), self._levers)


class SimulatedRC:
    """The operator's remote control as CAN frames (``RcCommand`` + ``RcStatus``), for simulation and tests.

    Args:
        codec: encoder of the frames.
        period_s: cycle time of both frames [s] (DBC: 20 ms).
    """

    def __init__(self, codec: ValveCodec, period_s: float = 0.02) -> None:
        if not period_s > 0:
            raise ValueError(f'simulated RC period_s: {period_s} must be > 0 [s]')
        self.codec = codec
        self.period_s = float(period_s)
        self.levers: tuple[int, int, int, int] = NEUTRAL4
        self.enable = False
        self.estop = False
        self.frames_sent = 0
        self._counter = 0
        self._next: float | None = None

    def frames(self, timestamp: float = 0.0) -> list[can.Message]:
        """One cycle: the lever frame and the status frame, with the next counter."""
        c = self._counter
        self._counter = (c + 1) % COUNTER_MODULO
        return [self.codec.encode_rc(self.levers, c, timestamp=timestamp),
                self.codec.encode_rc_status(bool(self.enable), c, estop=bool(self.estop), timestamp=timestamp)]

    def due(self, now: float) -> bool:
        """True when a cycle is due at ``now`` [s] (call ``frames`` then); keeps the period without drift."""
        if self._next is None or now >= self._next + self.period_s:
            self._next = now + self.period_s
            return True
        if now >= self._next:
            self._next += self.period_s
            return True
        return False

    def send(self, bus: can.BusABC, timestamp: float = 0.0) -> None:
        """Send one cycle on ``bus``."""
        for msg in self.frames(timestamp):
            bus.send(msg)
        self.frames_sent += 2
