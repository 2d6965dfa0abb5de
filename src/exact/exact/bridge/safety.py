"""Safety envelope and watchdog of the valve bridge: pure logic, time passed in by the caller.

Nothing here reads a clock, touches a bus or imports ROS: every method that depends on time takes
``now`` [s], so the logic is tested exhaustively with synthetic time and the node only wires it to timers
and topics. Two clocks: ``now`` is a steady (monotonic) clock that drives the watchdog and the ticks;
the command stamps are compared with ``stamp_now`` (the publishers' clock, ROS time; ``now`` if not given),
so a stopped or jumping ROS clock (``use_sim_time``) can never hold the valves open.

Rules (drive-by-wire practice: the panda/openpilot safety model, ISO 13849 thinking; docs/safety.md):

- Neutral (8190 = hydraulic lock) at start, on disarm, on e-stop, on fault, and whenever the last
  accepted command is older than ``watchdog_timeout_s``.
- Commands are accepted only while armed, with 4 finite integral values in 0..16380 and a stamp that
  is neither too old, too far in the future, nor older than / equal to the last accepted one.
- Output = target clamped to the per-joint envelope, then slew-limited: the deviation from neutral
  grows by at most ``slew_rate * min(dt, control_period_s)`` counts per tick ("ramp up slow"), a move
  toward neutral is applied at once ("ramp down fast"), and a move across neutral goes to neutral at
  once and then ramps away on the other side like a start from neutral (in the same tick).
- E-stop is latched: only ``reset_estop`` clears it, and it leads to DISARMED, never to ARMED.
- Operator consent (``require_consent``): arming needs the operator's remote control fresh, its
  autonomy enable (dead-man) held and every lever near neutral; releasing the enable or losing the RC
  disarms. A lever moved further than ``takeover_threshold`` from neutral while armed takes over at once:
  the operator's command is the output from that tick on (clamped to the envelope, not slewed: the
  operator's hand is the rate limit), state OPERATOR, and autonomy stays disarmed until the enable has
  been released and pressed again. While not armed, a fresh RC command is forwarded the same way
  (manual driving through the bridge); with the RC lost the output is neutral.
- One command source: after arming, the first accepted command's ``source`` is the only one; a command
  from another source is refused and faults the bridge (``foreign_source``).

Timing bound: the output is neutral on every tick with ``now - t_cmd > watchdog_timeout_s`` (``t_cmd``
the receipt time of the last accepted command), so with a tick period ``T`` the bus carries neutral
no later than ``t_cmd + watchdog_timeout_s + T``.
"""

from __future__ import annotations

import math
import numbers
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from exact.constants import JOINT_NAMES, NEUTRAL, VALVE_MAX, VALVE_MIN

#: Bridge states (same numbers as exact_msgs/BridgeStatus STATE_*).
STATE_DISARMED = 0
STATE_ARMED = 1
STATE_WATCHDOG_NEUTRAL = 2
STATE_ESTOP = 3
STATE_FAULT = 4
STATE_OPERATOR = 5
STATE_NAMES: dict[int, str] = {
    STATE_DISARMED: 'DISARMED',
    STATE_ARMED: 'ARMED',
    STATE_WATCHDOG_NEUTRAL: 'WATCHDOG_NEUTRAL',
    STATE_ESTOP: 'ESTOP',
    STATE_FAULT: 'FAULT',
    STATE_OPERATOR: 'OPERATOR',
}

#: Reasons a submitted command is refused, in the order they are checked.
REJECT_REASONS: tuple[str, ...] = (
    'bad_time',  # ``now`` not finite or earlier than a previous ``now`` (also faults the bridge)
    'foreign_source',  # armed and locked to another command source (also faults the bridge)
    'bad_shape',  # not 4 values
    'bad_type',  # a value that is not a real number (bool, str, None, ...)
    'non_finite',  # NaN or +-inf
    'non_integer',  # a fractional value (8190.5); integral floats (8190.0) are accepted
    'out_of_range',  # outside 0..16380 [counts]
    'bad_stamp',  # stamp not a finite number
    'stale_stamp',  # now - stamp > max_stamp_age_s
    'future_stamp',  # stamp - now > max_future_s
    'duplicate_stamp',  # stamp equal to the last accepted one (a repeat)
    'reordered_stamp',  # stamp older than the last accepted one
    'estop',  # e-stop latched
    'fault',  # bridge in FAULT
    'not_armed',  # disarmed
)

NEUTRAL4: tuple[int, int, int, int] = (NEUTRAL, NEUTRAL, NEUTRAL, NEUTRAL)
_NEUTRAL_ARRAY = np.array(NEUTRAL4, dtype=np.uint16)
_NEUTRAL_ARRAY.flags.writeable = False
_N_JOINTS = len(JOINT_NAMES)
#: Tolerance added before flooring ``slew_rate * dt`` so that exact products survive rounding [counts].
_STEP_EPS = 1e-6


def _four(value: Any, name: str, kind: type) -> tuple:
    try:
        items = tuple(value)
    except TypeError:
        items = (value,) * _N_JOINTS  # one number for every joint
    if len(items) != _N_JOINTS:
        raise ValueError(f'{name}: expected {_N_JOINTS} values {JOINT_NAMES}, got {len(items)}')
    out = []
    for joint, v in zip(JOINT_NAMES, items):
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise ValueError(f'{name}.{joint}: expected a number, got {v!r}')
        if kind is int:
            if not float(v).is_integer():
                raise ValueError(f'{name}.{joint}: expected an integer count, got {v!r}')
            v = int(v)
        else:
            v = float(v)
        out.append(v)
    return tuple(out)


@dataclass(frozen=True)
class SafetyConfig:
    """Safety envelope and timing of the valve bridge.

    Attributes:
        envelope_min: lowest valve command per joint (swing, boom, stick, bucket) [counts]; <= 8190.
        envelope_max: highest valve command per joint [counts]; >= 8190. Neutral must lie inside the
            envelope so that neutral is always a permitted output.
        slew_rate: largest growth of |command - 8190| per joint [counts/s] ("ramp up slow"); moves
            toward neutral are not limited. Per tick the step is ``floor(slew_rate * min(dt,
            control_period_s))`` with ``dt`` the time since the previous tick.
        watchdog_timeout_s: a command older than this (since its receipt) is replaced by neutral [s].
        control_period_s: nominal tick period of the bridge [s]; also caps ``dt`` in the slew step so a
            late tick never gets a larger step. Must not exceed the watchdog timeout.
        max_stamp_age_s: a command whose stamp is older than this at receipt is refused [s].
        max_future_s: a command whose stamp lies further than this in the future is refused [s].
        rc_timeout_s: remote-control input older than this is lost (consent released) [s].
        takeover_threshold: an RC lever further than this from neutral takes over from autonomy [counts].
        require_consent: arming needs the operator's enable (``observe_operator``); the bridge node always
            sets it (``exact.bridge.limits.narrow``); off for the pure logic's own tests and tools.
    """

    # ``tuple[x, ...]`` (length checked in ``__post_init__``) rather than ``tuple[x, x, x, x]``: the
    # fixed-length branch of ``exact.config._convert`` swaps hint and value (reported to the lead).
    envelope_min: tuple[int, ...] = (NEUTRAL - 6000,) * 4
    envelope_max: tuple[int, ...] = (NEUTRAL + 6000,) * 4
    slew_rate: tuple[float, ...] = (20000.0,) * 4
    watchdog_timeout_s: float = 0.2
    control_period_s: float = 0.01
    max_stamp_age_s: float = 0.2
    max_future_s: float = 0.05
    rc_timeout_s: float = 0.2
    takeover_threshold: int = 1000
    require_consent: bool = False

    def __post_init__(self) -> None:
        lo = _four(self.envelope_min, 'envelope_min', int)
        hi = _four(self.envelope_max, 'envelope_max', int)
        rate = _four(self.slew_rate, 'slew_rate', float)
        object.__setattr__(self, 'envelope_min', lo)
        object.__setattr__(self, 'envelope_max', hi)
        object.__setattr__(self, 'slew_rate', rate)
        for joint, a, b in zip(JOINT_NAMES, lo, hi):
            if not VALVE_MIN <= a <= NEUTRAL:
                raise ValueError(f'envelope_min.{joint}: {a} must lie in {VALVE_MIN}..{NEUTRAL} [counts]')
            if not NEUTRAL <= b <= VALVE_MAX:
                raise ValueError(f'envelope_max.{joint}: {b} must lie in {NEUTRAL}..{VALVE_MAX} [counts]')
        for joint, r in zip(JOINT_NAMES, rate):
            if not (math.isfinite(r) and r > 0):
                raise ValueError(f'slew_rate.{joint}: {r} must be a positive finite number [counts/s]')
        for name in ('watchdog_timeout_s', 'control_period_s', 'max_stamp_age_s', 'rc_timeout_s'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (math.isfinite(v) and v > 0):
                raise ValueError(f'{name}: {v!r} must be a positive finite number [s]')
        v = self.max_future_s
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (math.isfinite(v) and v >= 0):
            raise ValueError(f'max_future_s: {v!r} must be a finite number >= 0 [s]')
        t = self.takeover_threshold
        if isinstance(t, bool) or not isinstance(t, numbers.Integral) or not 0 < t <= NEUTRAL:
            raise ValueError(f'takeover_threshold: {t!r} must be an integer in 1..{NEUTRAL} [counts]')
        if not isinstance(self.require_consent, bool):
            raise ValueError(f'require_consent: {self.require_consent!r} must be true or false')
        if self.control_period_s > self.watchdog_timeout_s:
            raise ValueError(
                f'control_period_s ({self.control_period_s} s) must not exceed watchdog_timeout_s '
                f'({self.watchdog_timeout_s} s): the watchdog acts on ticks'
            )

    @classmethod
    def symmetric(cls, deflection: int = 6000, slew_rate: float = 20000.0, **kwargs: Any) -> SafetyConfig:
        """Config with the envelope ``8190 +- deflection`` [counts] and one slew rate [counts/s] for all joints."""
        return cls(
            envelope_min=(NEUTRAL - deflection,) * 4,
            envelope_max=(NEUTRAL + deflection,) * 4,
            slew_rate=(float(slew_rate),) * 4,
            **kwargs,
        )

    def max_step(self, dt: float) -> tuple[int, int, int, int]:
        """Largest growth of |command - neutral| per joint in a tick ``dt`` [s] after the previous one [counts]."""
        if not math.isfinite(dt) or dt <= 0:
            return (0, 0, 0, 0)
        dt = min(dt, self.control_period_s)
        return tuple(int(math.floor(r * dt + _STEP_EPS)) for r in self.slew_rate)  # type: ignore[return-value]


class LimitFlags(NamedTuple):
    """What ``limit_command`` changed, per joint (``JOINT_NAMES`` order)."""

    clamped: tuple[bool, ...]  # target outside the envelope, clamped to its edge
    slewed: tuple[bool, ...]  # output held back by the slew limit (differs from the clamped target)
    invalid: tuple[bool, ...]  # target NaN/inf: neutral used for that joint

    @property
    def any_clamped(self) -> bool:
        return any(self.clamped)

    @property
    def any_slewed(self) -> bool:
        return any(self.slewed)


def _limit_values(
    target: tuple[int, ...], previous: tuple[int, ...], lo: tuple[int, ...], hi: tuple[int, ...], steps: tuple[int, ...]
) -> tuple[tuple[int, ...], tuple[bool, ...], tuple[bool, ...]]:
    """Core of the limiter on integer tuples (shared by ``limit_command`` and the state machine)."""
    out = []
    clamped = []
    slewed = []
    n = NEUTRAL
    for t, p, a, b, s in zip(target, previous, lo, hi, steps):
        if t < a:
            c, cl = a, True
        elif t > b:
            c, cl = b, True
        else:
            c, cl = t, False
        dc = c - n
        dp = p - n
        if dc == 0:
            o = n
        else:
            # Allowed distance from neutral: grow from |p - n| when on the same side, else from 0.
            if (dc > 0 and dp > 0) or (dc < 0 and dp < 0):
                allowed = (dp if dp > 0 else -dp) + s
            else:
                allowed = s
            if dc > 0:
                o = c if dc <= allowed else n + allowed
            else:
                o = c if -dc <= allowed else n - allowed
        out.append(o)
        clamped.append(cl)
        slewed.append(o != c)
    return tuple(out), tuple(clamped), tuple(slewed)


def limit_command(
    target: Any, previous: Any, config: SafetyConfig, dt: float
) -> tuple[np.ndarray, LimitFlags]:
    """Make one valve command safe: clamp to the envelope, then slew-limit away from neutral.

    Pure function (style of LeRobot's ``ensure_safe_goal_position``), used by ``SafetyStateMachine.tick``.

    Args:
        target: wanted command, 4 numbers [counts]; NaN/inf joints become neutral (flagged ``invalid``),
            finite values are rounded to the nearest count.
        previous: the previous output, 4 integers [counts] (neutral for a start from rest).
        config: envelope and slew rates.
        dt: time since the previous output [s]; the step is ``floor(slew_rate * min(dt,
            control_period_s))``, zero for ``dt <= 0`` or non-finite ``dt``.

    Returns:
        ``(output, flags)``: ``output`` a ``(4,)`` uint16 array inside the envelope, ``flags`` what changed.
    """
    t = np.asarray(target, dtype=np.float64).reshape(-1)
    p = np.asarray(previous, dtype=np.float64).reshape(-1)
    if t.shape != (_N_JOINTS,) or p.shape != (_N_JOINTS,):
        raise ValueError(f'target and previous must hold {_N_JOINTS} values, got {t.shape} and {p.shape}')
    invalid = tuple(bool(x) for x in ~np.isfinite(t))
    if not np.all(np.isfinite(p)):
        raise ValueError(f'previous output must be finite, got {p.tolist()}')
    t_int = tuple(NEUTRAL if bad else int(round(x)) for x, bad in zip(t.tolist(), invalid))
    p_int = tuple(int(round(x)) for x in p.tolist())
    out, clamped, slewed = _limit_values(t_int, p_int, config.envelope_min, config.envelope_max, config.max_step(dt))
    return np.array(out, dtype=np.uint16), LimitFlags(clamped, slewed, invalid)


@dataclass(frozen=True)
class EventResult:
    """Outcome of ``submit``/``arm``/... : truthy when accepted; ``reason`` says why not (or what happened)."""

    ok: bool
    reason: str = ''

    def __bool__(self) -> bool:
        return self.ok


class TickResult(NamedTuple):
    """What one control tick produced and changed.

    Attributes:
        output: valve command to send, ``(4,)`` uint16 [counts], read-only (copy it to modify).
        state: bridge state after the tick (``STATE_*``).
        clamped: the envelope changed the target of this tick.
        slewed: the slew limit held the output back this tick.
        watchdog_tripped: the watchdog switched to neutral during this tick.
        neutral_reason: why the output is neutral ('' when following a command or the operator):
            'disarmed', 'estop', 'fault', 'watchdog', 'no_command', 'rc_lost'.
        changed: the output differs from the previous tick's output.
    """

    output: np.ndarray
    state: int
    clamped: bool
    slewed: bool
    watchdog_tripped: bool
    neutral_reason: str
    changed: bool


@dataclass
class SafetyCounters:
    """Running counters of the state machine (never reset; the node publishes them)."""

    commands_received: int = 0  # submit() calls
    commands_accepted: int = 0
    commands_rejected: int = 0
    rejected_by_reason: Counter = field(default_factory=Counter)  # keys: REJECT_REASONS
    commands_clamped: int = 0  # accepted commands changed by the envelope or the slew limit (once each)
    watchdog_trips: int = 0  # switches from ARMED to WATCHDOG_NEUTRAL
    ticks: int = 0
    ticks_clamped: int = 0
    ticks_slewed: int = 0
    estops: int = 0  # e-stop latches (not repeated estop() calls while latched)
    faults: int = 0
    takeovers: int = 0  # RC lever past the threshold while armed: the operator took over
    consent_losses: int = 0  # armed, then the enable was released or the RC lost
    arms_refused: int = 0  # arm() refused (no consent, estop, fault)
    operator_ticks: int = 0  # ticks whose output was the operator's RC command


@dataclass(frozen=True)
class OperatorInput:
    """What the operator's remote control says now (fresh, checked frames only; ``None`` = RC lost).

    Attributes:
        values: RC lever commands in ``JOINT_NAMES`` order [counts], each in 0..16380.
        enable: the autonomy enable (dead-man) is held.
        estop: the RC's emergency-stop button is pressed.
    """

    values: tuple[int, int, int, int]
    enable: bool
    estop: bool = False


class SafetyStateMachine:
    """Arming, e-stop latch, watchdog and envelope of the valve bridge (pure; time given as ``now`` [s]).

    States (``state``): DISARMED -> ``arm`` -> ARMED; ARMED/WATCHDOG_NEUTRAL -> ``disarm`` -> DISARMED;
    ARMED <-> WATCHDOG_NEUTRAL by the watchdog (back to ARMED on the next accepted command); any state
    -> ``estop`` -> ESTOP (latched; ``reset_estop`` -> DISARMED); any state -> ``fault`` -> FAULT
    (``clear_fault`` -> DISARMED). E-stop outranks fault. Armed with no command yet, the state is ARMED
    and the output neutral; after ``watchdog_timeout_s`` without a command it becomes WATCHDOG_NEUTRAL.

    ``now`` must never decrease between calls: a decreasing or non-finite ``now`` faults the bridge.
    """

    def __init__(self, config: SafetyConfig | None = None) -> None:
        self.config = config if config is not None else SafetyConfig()
        c = self.config
        self._lo = c.envelope_min
        self._hi = c.envelope_max
        self._timeout = float(c.watchdog_timeout_s)
        self._period = float(c.control_period_s)
        self._max_age = float(c.max_stamp_age_s)
        self._max_future = float(c.max_future_s)
        self._nominal_steps = c.max_step(c.control_period_s)
        self.counters = SafetyCounters()
        self._estop = False
        self._fault: str | None = None
        self._armed = False
        self._armed_at = 0.0
        self._stale = False
        self._target: tuple[int, ...] | None = None
        self._target_time: float | None = None  # receipt time of the target (watchdog reference)
        self._target_flagged = False
        self._last_stamp = -math.inf
        self._last_accept_time: float | None = None
        self._prev: tuple[int, ...] = NEUTRAL4
        self._last_tick: float | None = None
        self._last_now = -math.inf
        self._clock_fault = False
        self._last_out: tuple[int, ...] = NEUTRAL4  # output of the previous tick (for ``changed``)
        self._operator: OperatorInput | None = None  # latest fresh RC input (observe_operator)
        self._takeover = False  # the operator took over: OPERATOR until re-armed
        #: The enable must be seen released before the next arming (each arming needs its own press; also at
        #: start and after a reconfigure: an enable held since before is no press).
        self._rearm_block = True
        self._enable_prev = False
        self._source: Any = None  # command source locked after arming
        #: Arm on the rising edge of the RC enable (the node sets it while active).
        self.arm_on_enable = False
        self._out_array = _NEUTRAL_ARRAY
        self._out_array_of: tuple[int, ...] = NEUTRAL4
        self._detail = 'disarmed'

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> int:
        """Current state (``STATE_*``)."""
        if self._estop:
            return STATE_ESTOP
        if self._fault is not None:
            return STATE_FAULT
        if not self._armed:
            return STATE_OPERATOR if self._takeover else STATE_DISARMED
        if self._stale:
            return STATE_WATCHDOG_NEUTRAL
        return STATE_ARMED

    @property
    def state_name(self) -> str:
        return STATE_NAMES[self.state]

    @property
    def detail(self) -> str:
        """Human-readable reason for the current state (BridgeStatus.detail)."""
        return self._detail

    @property
    def estop_latched(self) -> bool:
        return self._estop

    @property
    def fault_reason(self) -> str | None:
        return self._fault

    @property
    def source(self) -> Any:
        """The locked command source (``None`` when not armed or nothing accepted yet)."""
        return self._source

    @property
    def operator(self) -> OperatorInput | None:
        """The latest RC input given to ``observe_operator`` (``None`` = lost)."""
        return self._operator

    @property
    def output(self) -> tuple[int, int, int, int]:
        """Last output [counts] (neutral before the first tick and after disarm/estop/fault)."""
        return self._prev  # type: ignore[return-value]

    @property
    def target(self) -> tuple[int, int, int, int] | None:
        """Accepted command being followed (unclamped) [counts], ``None`` when none."""
        return self._target  # type: ignore[return-value]

    def last_command_age(self, now: float) -> float:
        """Age of the last accepted command [s] at ``now``; -1 when none was accepted yet."""
        if self._last_accept_time is None:
            return -1.0
        return max(0.0, now - self._last_accept_time)

    # ------------------------------------------------------------------ internals
    def _clock(self, now: Any) -> bool:
        """Record ``now``; fault (and return False) if it is not finite or went backwards."""
        try:
            if self._last_now <= now < math.inf:  # fast path (False for NaN)
                self._last_now = now
                return True
        except TypeError:
            pass
        try:
            ok = math.isfinite(now)
        except TypeError:
            ok = False
        if not ok:
            self._set_fault(f'time not finite: {now!r}')
            self._clock_fault = True
            return False
        if now < self._last_now:
            self._set_fault(f'time went backwards: {now} after {self._last_now} [s]')
            self._clock_fault = True
            return False
        self._last_now = now
        return True

    def _set_fault(self, reason: str) -> None:
        if self._fault is None:
            self.counters.faults += 1
        self._fault = reason
        self._unarm()
        if not self._estop:
            self._detail = f'fault: {reason}'

    def _unarm(self) -> None:
        if self._operator is not None and self._operator.enable:
            self._rearm_block = True  # an arm is consumed: the next one needs the enable released and pressed
        self._armed = False
        self._source = None
        self._stale = False
        self._target = None
        self._target_time = None
        self._prev = NEUTRAL4

    def _update_watchdog(self, now: float) -> bool:
        """Trip the watchdog if the command (or, with none yet, the arming) is too old; True on a trip."""
        if not self._armed or self._stale:
            return False
        since = 'command' if self._target_time is not None else 'arming'
        ref = self._target_time if self._target_time is not None else self._armed_at
        if now - ref > self._timeout:
            self._stale = True
            self._target = None
            self._target_time = None
            self._prev = NEUTRAL4  # what the valves do now: hydraulic lock
            self.counters.watchdog_trips += 1
            self._detail = f'watchdog: nothing accepted for {now - ref:.3f} s since {since} (timeout {self._timeout} s)'
            return True
        return False

    def _reject(self, reason: str) -> EventResult:
        self.counters.commands_rejected += 1
        self.counters.rejected_by_reason[reason] += 1
        return EventResult(False, reason)

    # ------------------------------------------------------------------ inputs
    def submit(self, values: Any, stamp: Any, now: float, stamp_now: Any = None, source: Any = None) -> EventResult:
        """Offer a received command; accepted ones become the target (see ``REJECT_REASONS``).

        Args:
            values: 4 valve values in ``JOINT_NAMES`` order [counts] (ints, or integral floats).
            stamp: the command's sample time, same clock as ``stamp_now`` [s].
            now: current steady time [s] (watchdog reference).
            stamp_now: current time of the stamps' clock (ROS time) [s]; ``None``: ``now``.
            source: who sent it (any hashable, e.g. the publisher's id); ``None``: not checked. Armed, the
                first accepted command's source is locked; another one is refused and faults the bridge.
        """
        self.counters.commands_received += 1
        if not self._clock(now):
            return self._reject('bad_time')
        self._update_watchdog(now)
        if source is not None and self._armed and self._source is not None and source != self._source:
            return self.foreign_source(f'command from {source!r} while locked to {self._source!r}', now)
        # values: worst problem over all joints, fixed precedence
        try:
            n = len(values)
        except TypeError:
            return self._reject('bad_shape')
        if n != _N_JOINTS:
            return self._reject('bad_shape')
        vals = []
        worst = 0  # 0 ok, 1 out_of_range, 2 non_integer, 3 non_finite, 4 bad_type
        for v in values:
            tv = type(v)
            if tv is int:
                iv = v
            elif tv is float or (isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_, numbers.Integral))):
                f = float(v)
                if f != f or f in (math.inf, -math.inf):
                    worst = max(worst, 3)
                    continue
                if not f.is_integer():
                    worst = max(worst, 2)
                    continue
                iv = int(f)
            elif isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_)):
                iv = int(v)
            else:
                worst = 4
                continue
            if iv < VALVE_MIN or iv > VALVE_MAX:
                worst = max(worst, 1)
            vals.append(iv)
        if worst:
            return self._reject(('', 'out_of_range', 'non_integer', 'non_finite', 'bad_type')[worst])
        # stamp
        if isinstance(stamp, bool) or not isinstance(stamp, numbers.Real) or not math.isfinite(stamp):
            return self._reject('bad_stamp')
        ref = now if stamp_now is None else stamp_now
        if isinstance(ref, bool) or not isinstance(ref, numbers.Real) or not math.isfinite(ref):
            return self._reject('bad_stamp')
        if ref - stamp > self._max_age:
            return self._reject('stale_stamp')
        if stamp - ref > self._max_future:
            return self._reject('future_stamp')
        if stamp == self._last_stamp:
            return self._reject('duplicate_stamp')
        if stamp < self._last_stamp:
            return self._reject('reordered_stamp')
        # state
        if self._estop:
            return self._reject('estop')
        if self._fault is not None:
            return self._reject('fault')
        if not self._armed:
            return self._reject('not_armed')
        if source is not None and self._source is None:
            self._source = source
        target = tuple(vals)
        self._target = target
        self._target_time = now
        self._last_stamp = stamp
        self._last_accept_time = now
        self._stale = False
        self.counters.commands_accepted += 1
        flagged = False
        for t, a, b in zip(target, self._lo, self._hi):
            if t < a or t > b:
                flagged = True
        if flagged:
            self.counters.commands_clamped += 1
        self._target_flagged = flagged
        self._detail = 'armed'
        return EventResult(True, 'accepted')

    def consent(self) -> str:
        """'' when the operator's consent allows arming now, else why not (always '' without ``require_consent``)."""
        if not self.config.require_consent:
            return ''
        op = self._operator
        if op is None:
            return 'no consent: remote control lost (no fresh RC frames)'
        if not op.enable:
            return 'no consent: autonomy enable not held on the remote control'
        if self._rearm_block:
            return 'no consent: release the autonomy enable, then press it again (each arming needs a press)'
        if self._deflected(op):
            return 'no consent: an RC lever is deflected'
        return ''

    def _deflected(self, op: OperatorInput) -> bool:
        t = self.config.takeover_threshold
        for v in op.values:
            if v - NEUTRAL > t or NEUTRAL - v > t:
                return True
        return False

    def arm(self, now: float) -> EventResult:
        """Enable output (DISARMED -> ARMED); refused while the e-stop is latched, in FAULT or without consent."""
        if not self._clock(now):
            self.counters.arms_refused += 1
            return EventResult(False, f'fault: {self._fault}')
        if self._armed:
            return EventResult(True, 'already armed')
        if self._estop:
            why = 'estop latched: reset_estop first (leads to DISARMED)'
        elif self._fault is not None:
            why = f'fault: {self._fault} (clear_fault first)'
        else:
            why = self.consent()
        if why:
            self.counters.arms_refused += 1
            return EventResult(False, why)
        self._takeover = False
        self._armed = True
        self._armed_at = now
        self._stale = False
        self._target = None
        self._target_time = None
        self._prev = NEUTRAL4
        self._detail = 'armed, waiting for a command'
        return EventResult(True, 'armed')

    def disarm(self, now: float | None = None) -> EventResult:
        """Disable output: neutral from the next tick, commands refused until ``arm``."""
        if now is not None:
            self._clock(now)
        was = self._armed
        self._unarm()
        if not self._estop and self._fault is None:
            self._detail = 'disarmed'
        return EventResult(True, 'disarmed' if was else 'already disarmed')

    def estop(self, now: float | None = None) -> EventResult:
        """Latch the emergency stop (from any state, never refused): neutral until ``reset_estop``."""
        if now is not None and math.isfinite(now) and now >= self._last_now:
            self._last_now = now
        if not self._estop:
            self.counters.estops += 1
        self._estop = True
        self._unarm()
        self._detail = 'estop latched'
        return EventResult(True, 'estop latched')

    def reset_estop(self, now: float) -> EventResult:
        """Clear the e-stop latch; the bridge goes to DISARMED (or FAULT if a fault remains), never ARMED."""
        self._clock(now)
        if not self._estop:
            return EventResult(True, 'no estop latched')
        self._estop = False
        self._unarm()
        self._detail = f'fault: {self._fault}' if self._fault is not None else 'disarmed (estop reset)'
        return EventResult(True, 'estop reset: disarmed')

    def fault(self, reason: str, now: float | None = None) -> EventResult:
        """Enter FAULT (bus error, bad configuration, ...): neutral until ``clear_fault``."""
        if now is not None and math.isfinite(now) and now >= self._last_now:
            self._last_now = now
        self._set_fault(str(reason) or 'unspecified fault')
        return EventResult(True, f'fault: {self._fault}')

    def foreign_source(self, reason: str, now: float | None = None) -> EventResult:
        """A command from a second source while armed: refused (``foreign_source``) and the bridge faults."""
        self.fault(f'second command source: {reason}', now)
        return self._reject('foreign_source')

    def observe_operator(self, op: OperatorInput | None, now: float) -> str:
        """The RC input now (``None`` = lost); disarm, take over or arm by it. Returns what happened ('' = nothing).

        Call it every tick before ``tick`` (and on every RC frame). An RC e-stop latches the e-stop; armed, a
        lever past ``takeover_threshold`` takes over and a released enable (or a lost RC) disarms; a rising
        edge of the enable arms when consent allows it (``consent``).
        """
        self._operator = op
        enable = op is not None and op.enable
        event = ''
        if op is not None and op.estop and not self._estop:
            self.estop(now)
            event = 'estop'
        if not self.config.require_consent:
            self._enable_prev = enable
            return event
        if self._armed:
            if op is not None and self._deflected(op):
                self._unarm()
                self._takeover = True
                self.counters.takeovers += 1
                self._detail = 'operator takeover: RC lever past the threshold, autonomy disarmed'
                event = 'takeover'
            elif not enable:
                self._unarm()
                self._rearm_block = True  # also after an RC loss: only a frame saying 'released' clears it
                self.counters.consent_losses += 1
                self._detail = 'disarmed: ' + ('remote control lost' if op is None else 'autonomy enable released')
                event = 'consent_lost'
        if op is not None and not op.enable:
            self._rearm_block = False
        if op is None:
            self._takeover = False
        if enable and not self._enable_prev and not self._armed and event == '' and self.arm_on_enable:
            if self.arm(now):
                event = 'armed'
        self._enable_prev = enable
        return event

    def clear_fault(self, now: float) -> EventResult:
        """Leave FAULT to DISARMED (the e-stop latch, if set, stays).

        After a clock fault (``now`` went backwards, e.g. a simulation-time reset) ``now`` becomes the
        new time base: the previous tick time, the last accepted stamp and command time are forgotten.
        """
        if self._fault is None:
            return EventResult(True, 'no fault')
        if self._clock_fault and isinstance(now, numbers.Real) and math.isfinite(now):
            self._last_now = -math.inf
            self._last_tick = None
            self._last_stamp = -math.inf
            self._last_accept_time = None
        self._fault = None
        self._clock_fault = False
        if not self._clock(now):  # a bad clock faults again at once
            return EventResult(False, f'fault: {self._fault}')
        self._unarm()
        self._detail = 'estop latched' if self._estop else 'disarmed (fault cleared)'
        return EventResult(True, 'fault cleared: disarmed')

    def _operator_output(self, values: tuple[int, ...]) -> tuple[int, ...]:
        """The operator's command clamped to the envelope (no slew limit)."""
        out = []
        for v, a, b in zip(values, self._lo, self._hi):
            out.append(a if v < a else b if v > b else v)
        return tuple(out)

    # ------------------------------------------------------------------ control cycle
    def tick(self, now: float) -> TickResult:
        """One control cycle at ``now`` [s]: the valve command to send and what was changed.

        Output is neutral unless ARMED with an accepted command not older than the watchdog timeout;
        otherwise the target is clamped and slew-limited from the previous output (``limit_command``).
        A tick more than ``watchdog_timeout_s`` after the previous one ramps from neutral (the valve
        controller's own watchdog has locked the valves meanwhile).
        """
        self.counters.ticks += 1
        tripped = False
        if self._clock(now):
            tripped = self._update_watchdog(now)
            last = self._last_tick
            if last is None:
                dt = self._period
            else:
                dt = now - last
                if dt > self._timeout:
                    self._prev = NEUTRAL4
            self._last_tick = now
        else:
            dt = 0.0
        state = self.state
        clamped = slewed = False
        if state == STATE_ARMED and self._target is not None:
            steps = self._nominal_steps if dt >= self._period else self.config.max_step(dt)
            out, cl, sl = _limit_values(self._target, self._prev, self._lo, self._hi, steps)
            clamped = True in cl
            slewed = True in sl
            if clamped:
                self.counters.ticks_clamped += 1
            if slewed:
                self.counters.ticks_slewed += 1
                if not self._target_flagged:
                    self._target_flagged = True
                    self.counters.commands_clamped += 1
            reason = ''
        elif state in (STATE_DISARMED, STATE_OPERATOR) and self.config.require_consent and self._operator is not None:
            out = self._operator_output(self._operator.values)
            self.counters.operator_ticks += 1
            reason = ''
        else:
            out = NEUTRAL4
            if state == STATE_ARMED:
                reason = 'no_command'
            elif state in (STATE_DISARMED, STATE_OPERATOR) and self.config.require_consent:
                reason = 'rc_lost'
            else:
                reason = ('disarmed', '', 'watchdog', 'estop', 'fault', 'rc_lost')[state]
        self._prev = out
        changed = out != self._last_out
        self._last_out = out
        if out is NEUTRAL4 or out == NEUTRAL4:
            arr = _NEUTRAL_ARRAY
        elif out == self._out_array_of:
            arr = self._out_array
        else:
            arr = np.array(out, dtype=np.uint16)
            arr.flags.writeable = False
            self._out_array, self._out_array_of = arr, out
        return TickResult(arr, state, clamped, slewed, tripped, reason, changed)
