"""ExACT core: the CAN valve bridge (DBC codec, safety envelope and watchdog, bus logs), ROS-free.

- ``codec``: ``ValveCodec`` encodes/decodes the frames of ``params/can/exact_excavator.dbc`` with a
  rolling counter and CRC.
- ``safety``: ``SafetyStateMachine`` (arming, latched e-stop, watchdog, envelope, slew limit) and the
  pure ``limit_command``; time is always passed in.
- ``core``: ``ValveBridge``, the two combined with bus-send bookkeeping (what the can_bridge node wraps).
- ``canlog``: ``FrameLogger`` and ``validate_log`` for candump/BLF recordings.
"""

from exact.bridge.canlog import FrameLogger, LogReport, Violation, read_log, validate_log
from exact.bridge.codec import EncodeError, FrameError, Heartbeat, ValveCodec, ValveFrame, crc4_interlaken
from exact.bridge.core import BridgeStatusData, BridgeStep, ValveBridge
from exact.bridge.safety import (
    STATE_ARMED,
    STATE_DISARMED,
    STATE_ESTOP,
    STATE_FAULT,
    STATE_NAMES,
    STATE_WATCHDOG_NEUTRAL,
    EventResult,
    LimitFlags,
    SafetyConfig,
    SafetyCounters,
    SafetyStateMachine,
    TickResult,
    limit_command,
)

__all__ = [
    'STATE_ARMED',
    'STATE_DISARMED',
    'STATE_ESTOP',
    'STATE_FAULT',
    'STATE_NAMES',
    'STATE_WATCHDOG_NEUTRAL',
    'BridgeStatusData',
    'BridgeStep',
    'EncodeError',
    'EventResult',
    'FrameError',
    'FrameLogger',
    'Heartbeat',
    'LimitFlags',
    'LogReport',
    'SafetyConfig',
    'SafetyCounters',
    'SafetyStateMachine',
    'TickResult',
    'ValveBridge',
    'ValveCodec',
    'ValveFrame',
    'Violation',
    'crc4_interlaken',
    'limit_command',
    'read_log',
    'validate_log',
]
