"""Hard limits of the valve path: the commissioning file, compiled-in maxima, and narrowing only.

The limits the machine was commissioned with live in ONE file, ``params/can/safety_limits.yaml``, read once
when the bridge process starts (``load_limits``) and checked against the maxima compiled into this module
(``HARD_MAXIMA``: nothing wider than these is ever accepted, whatever the file says). The bridge node's own
parameters may only *narrow* them (``narrow``): a parameter wider than the commissioned limit is an error that
names the parameter, never a silent widening. The node declares those parameters read-only, so another
process cannot change them at run time, and a lifecycle reconfigure applies the same limits object again.

Who may change what: the commissioning file is the machine's (root-owned on the excavator PC, changed by the
commissioning engineer with the machine locked out); the node parameters are the integrator's (launch files,
may only narrow); nothing is changed at run time.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from exact.bridge.safety import SafetyConfig
from exact.config import ConfigError, read_yaml
from exact.constants import JOINT_NAMES, NEUTRAL, VALVE_MAX, VALVE_MIN
from exact.resources import params_path

#: Commissioning file inside the params/ folder.
LIMITS_FILE = 'can/safety_limits.yaml'

#: Compiled-in maxima: the widest value any commissioning file may give (ISO 13849 thinking: the safety
#: function's reaction time and the bus's range are fixed at design time, not by configuration).
HARD_MAXIMA: dict[str, float] = {
    'watchdog_timeout_s': 0.25,  # [s] longest time a command may drive the valves after its receipt
    'max_stamp_age_s': 0.5,  # [s] oldest command stamp accepted at receipt
    'max_future_s': 0.1,  # [s] furthest-ahead command stamp accepted
    'rc_timeout_s': 0.25,  # [s] RC frames older than this = RC lost (enable released)
    'slew_rate': 100000.0,  # [counts/s] fastest growth of |command - 8190|
}
#: Narrowest takeover threshold a file may give [counts from neutral] (below it lever noise would take over).
MIN_TAKEOVER_THRESHOLD = 100


@dataclass(frozen=True)
class SafetyLimits:
    """The commissioned limits of the valve path (``params/can/safety_limits.yaml``).

    Attributes:
        envelope_min: lowest valve command per joint (swing, boom, stick, bucket) [counts], in 0..8190.
        envelope_max: highest valve command per joint [counts], in 8190..16380.
        slew_rate: largest growth of |command - 8190| per joint [counts/s], at most ``HARD_MAXIMA``.
        watchdog_timeout_s: a command drives the valves at most this long after its receipt [s] (<= 0.25).
        max_stamp_age_s: commands stamped longer ago at receipt are refused [s].
        max_future_s: commands stamped further ahead are refused [s].
        rc_timeout_s: remote-control frames older than this count as lost; the autonomy enable as released [s].
        takeover_threshold: an RC lever further than this from neutral takes over from autonomy [counts].
        source: the file the limits were read from ('' when built in code).
    """

    envelope_min: tuple[int, ...]
    envelope_max: tuple[int, ...]
    slew_rate: tuple[float, ...]
    watchdog_timeout_s: float
    max_stamp_age_s: float
    max_future_s: float
    rc_timeout_s: float
    takeover_threshold: int
    source: str = ''

    def __post_init__(self) -> None:
        where = self.source or 'safety limits'
        for name in ('envelope_min', 'envelope_max', 'slew_rate'):
            v = getattr(self, name)
            if not isinstance(v, (list, tuple)) or len(v) != len(JOINT_NAMES):
                raise ConfigError(f'{where}: {name}: expected {len(JOINT_NAMES)} values {JOINT_NAMES}, got {v!r}')
            object.__setattr__(self, name, tuple(v))
        for joint, lo, hi in zip(JOINT_NAMES, self.envelope_min, self.envelope_max):
            if not (_integral(lo) and VALVE_MIN <= lo <= NEUTRAL):
                raise ConfigError(f'{where}: envelope_min.{joint}: {lo!r} must be an integer in {VALVE_MIN}..{NEUTRAL}')
            if not (_integral(hi) and NEUTRAL <= hi <= VALVE_MAX):
                raise ConfigError(f'{where}: envelope_max.{joint}: {hi!r} must be an integer in {NEUTRAL}..{VALVE_MAX}')
        for joint, r in zip(JOINT_NAMES, self.slew_rate):
            if not (_real(r) and 0 < r <= HARD_MAXIMA['slew_rate']):
                raise ConfigError(f"{where}: slew_rate.{joint}: {r!r} must lie in (0, {HARD_MAXIMA['slew_rate']}] "
                                  '[counts/s]')
        for name in ('watchdog_timeout_s', 'max_stamp_age_s', 'rc_timeout_s'):
            v = getattr(self, name)
            if not (_real(v) and 0 < v <= HARD_MAXIMA[name]):
                raise ConfigError(f'{where}: {name}: {v!r} must lie in (0, {HARD_MAXIMA[name]}] [s] '
                                  '(compiled-in maximum)')
        v = self.max_future_s
        if not (_real(v) and 0 <= v <= HARD_MAXIMA['max_future_s']):
            raise ConfigError(f"{where}: max_future_s: {v!r} must lie in [0, {HARD_MAXIMA['max_future_s']}] [s]")
        t = self.takeover_threshold
        if not (_integral(t) and MIN_TAKEOVER_THRESHOLD <= t <= NEUTRAL):
            raise ConfigError(f'{where}: takeover_threshold: {t!r} must be an integer in '
                              f'{MIN_TAKEOVER_THRESHOLD}..{NEUTRAL} [counts]')


def _real(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, numbers.Real) and math.isfinite(v)


def _integral(v: Any) -> bool:
    return _real(v) and float(v).is_integer()


def default_limits_path() -> Path:
    """``can/safety_limits.yaml`` of the params/ folder (:func:`exact.resources.params_dir`), beside the DBC."""
    return params_path(LIMITS_FILE)


def load_limits(path: str | Path | None = None) -> SafetyLimits:
    """Read and check the commissioning file; ``ConfigError`` naming the file and key if anything is wrong."""
    path = Path(path) if path is not None else default_limits_path()
    data = read_yaml(path)
    names = [f.name for f in fields(SafetyLimits) if f.name != 'source']
    unknown = sorted(set(data) - set(names))
    missing = [n for n in names if n not in data]
    if unknown:
        raise ConfigError(f'{path}: unknown key(s) {unknown}; expected {names}')
    if missing:
        raise ConfigError(f'{path}: missing key(s) {missing}')
    return SafetyLimits(**{n: data[n] for n in names}, source=str(path))


#: Node parameters that may narrow a limit: name -> how 'narrower' is judged.
NARROWABLE: dict[str, str] = {
    'envelope_min': 'higher',  # per joint, may only rise toward neutral
    'envelope_max': 'lower',
    'slew_rate': 'lower',
    'watchdog_timeout_s': 'lower',
    'max_stamp_age_s': 'lower',
    'max_future_s': 'lower',
    'rc_timeout_s': 'lower',
    'takeover_threshold': 'lower',  # a smaller lever deflection takes over: more permissive for the operator only
}


def narrow(limits: SafetyLimits, params: dict[str, Any], control_period_s: float) -> SafetyConfig:
    """The ``SafetyConfig`` of the commissioned ``limits`` narrowed by ``params``.

    A parameter that is absent, ``None`` or an empty list keeps the commissioned limit; one that is wider
    raises ``ValueError`` naming the parameter, the value and the limit (nothing is widened, nothing clamped).
    """
    values: dict[str, Any] = {}
    for name, how in NARROWABLE.items():
        lim = getattr(limits, name)
        want = params.get(name)
        if want is None or (isinstance(want, (list, tuple)) and len(want) == 0):
            values[name] = lim
            continue
        if isinstance(lim, tuple):
            if not isinstance(want, (list, tuple)) or len(want) != len(lim):
                raise ValueError(f'parameter {name}: expected {len(lim)} values {JOINT_NAMES}, got {want!r}')
            pairs = list(zip(JOINT_NAMES, want, lim))
        else:
            pairs = [('', want, lim)]
        for joint, w, li in pairs:
            if not _real(w):
                raise ValueError(f'parameter {name}{"." + joint if joint else ""}: {w!r} is not a finite number')
            wider = w < li if how == 'higher' else w > li
            if wider:
                raise ValueError(f'parameter {name}{"." + joint if joint else ""}: {w} is wider than the commissioned '
                                 f'limit {li} ({limits.source or "safety limits"}); parameters may only narrow it')
        values[name] = tuple(want) if isinstance(lim, tuple) else want
    return SafetyConfig(control_period_s=control_period_s, require_consent=True, **values)
