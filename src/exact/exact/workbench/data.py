"""Recordings for the workbench: bags -> checked, resampled segments on the model's time grid.

Any bag holding ``/excavator/valve_cmd`` (exact_msgs/ValveCommand) and ``/excavator/joint_states``
(sensor_msgs/JointState with the joints swing, boom, stick, bucket, in any order) works, whoever recorded it.

What is read and how (``load_dataset``):

- Joint positions come from the joint states' header stamps and positions. Their velocity field is ignored
  (often empty): velocities are derived from positions by the forward difference ``qdot[n] = (q[n+1] - q[n])
  / dt``, which is the velocity that command n causes under the simulator's explicit Euler step ``q[n+1] =
  q[n] + dt * qdot[n]`` (``exact.hydraulics.FitData.from_positions``).
- Every recording is put on the model's grid ``t0 + k * dt`` (positions linearly interpolated; on a bag
  recorded at the control rate this returns the samples themselves). The valve command of step n is the
  command in force at the middle of the step, ``t_n + dt / 2`` (zero-order hold): the command that drives
  the motion q[n] -> q[n+1], whatever the small offset between the two topics' stamps.
- Measured signals (issue 14) are optional: ``LoadOptions.signals`` names any numeric field of any topic
  (``SignalSpec``, ``--signal oil_temperature=/excavator/oil_temperature:temperature``; the field defaults by
  type: sensor_msgs/Temperature ``temperature`` [degC], FluidPressure ``fluid_pressure`` [Pa], std_msgs Float64 /
  Float32 ``data``). Each is put on the grid like the payload always was: the latest sample at each grid time
  (header stamp, or the log time for a message without a header), valid when it is at most ``max_gap`` old
  (older: the sample is dropped and warned, like a missing valve command). The payload is one such signal
  (``payload_topic``, std_msgs Float64/Float32 ``data`` [m^3 or kg], also ``--signal payload=TOPIC``); without it
  the payload effect is not diagnosable. ``time``, the time since the start of the recording (its first joint
  state) [s], is always a signal. Effects read signals by name (``exact.hydraulics.signals``).

Checks (never a silent wrong fit): a missing topic, joint names that are not the four joints, a valve value
outside 0..16380 counts, stamps that go backwards, a signal topic that is missing or empty, a field that is not
a number, or a non-finite signal value are errors naming the bag, topic and field; duplicated stamps
(the same timeline check as the training data: ``exact.data.bagio.clean_timeline``) and non-finite positions
are dropped and gaps (joint states or valve commands missing for longer than
``max_gap``) split the recording into segments, each with a warning saying what was dropped and how much.
Segments shorter than ``min_samples`` are dropped with a warning. Warnings are collected in
``Dataset.warnings`` and also issued as ``DataWarning``. Joint limits (``limits``, the machine file by
default): one-step samples within ``limit_margin`` of a limit are left out of fits (the joint was stopped
there, not moved by its valve) and free runs stop a joint at its limits, as the virtual excavator does; a
joint whose data go beyond the file's limits (another machine) gets none, with a warning.

Episodes are split into a fit set and a held-out set (``holdout``, evenly spread, deterministic); a single
recording is split in time (the last part held out).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exact.constants import CONTROL_PERIOD_S, JOINT_NAMES, VALVE_MAX, VALVE_MIN
from exact.data import bagio, schema
from exact.hydraulics import FitData, Signals, ValveModel
from exact.hydraulics.signals import check_name

PAYLOAD_TYPES = ('std_msgs/msg/Float64', 'std_msgs/msg/Float32')
#: Message type -> (default field, unit) of a signal topic.
SIGNAL_TYPES: dict[str, tuple[str, str]] = {
    'sensor_msgs/msg/Temperature': ('temperature', 'degC'),
    'sensor_msgs/msg/FluidPressure': ('fluid_pressure', 'Pa'),
    'std_msgs/msg/Float64': ('data', ''),
    'std_msgs/msg/Float32': ('data', ''),
}


@dataclass(frozen=True)
class SignalSpec:
    """A measured signal to read: its name for the effects, the topic and the message field.

    Attributes:
        name: Signal name (``exact.hydraulics.signals``: an identifier, e.g. 'oil_temperature').
        topic: The topic carrying it.
        field: Field of the message ('temperature', 'data', a dotted path 'a.b'); None: the default of its type
            (``SIGNAL_TYPES``).
        unit: Unit for reports; '' : the default of its type.
    """

    name: str
    topic: str
    field: str | None = None
    unit: str = ''

    def __post_init__(self) -> None:
        check_name(self.name, 'signal')
        if self.name == 'time':
            raise ValueError("signal 'time' is always there (time since the start of the recording); name yours "
                             'differently')
        if not isinstance(self.topic, str) or not self.topic.startswith('/'):
            raise ValueError(f'signal {self.name}: topic {self.topic!r} must start with "/"')

    @classmethod
    def parse(cls, text: str) -> SignalSpec:
        """``NAME=TOPIC[:FIELD]`` ('oil_temperature=/excavator/oil_temperature:temperature')."""
        name, eq, rest = text.partition('=')
        if not eq or not rest:
            raise ValueError(f'--signal {text!r}: expected NAME=TOPIC[:FIELD], e.g. '
                             f"'oil_temperature=/excavator/oil_temperature:temperature'")
        topic, _, fld = rest.partition(':')
        return cls(name.strip(), topic.strip(), fld.strip() or None)


class DataWarning(UserWarning):
    """Something in the recordings was dropped or changed; the message says what and how much."""


@dataclass(frozen=True)
class LoadOptions:
    """How recordings are read.

    Attributes:
        dt: Model control period [s]; the data are put on this grid.
        max_gap: A joint-state or valve-command gap longer than this splits a recording [s].
        min_samples: Segments with fewer grid samples are dropped (with a warning).
        holdout: Fraction of the episodes held out for evaluation, in [0, 0.9]; 0: evaluate on the fit data.
        payload_topic: Topic with the payload (std_msgs Float64/Float32 ``data``), or None (same as a
            ``SignalSpec('payload', topic, 'data')`` in ``signals``).
        signals: Measured signals to read (``SignalSpec``); ``time`` is always there.
        skip_bad: True: a bag that cannot be used is skipped with a warning instead of an error.
        limits: Joint limits (mechanical stops) the free runs stop at and near which one-step samples are left
            out: 'machine' (``params/machine/excavator_21t.yaml``), a machine YAML path, or None (no limits).
        limit_margin: Samples within this distance of a limit are left out of one-step fits [rad].
    """

    dt: float = CONTROL_PERIOD_S
    max_gap: float = 0.25
    min_samples: int = 20
    holdout: float = 0.25
    payload_topic: str | None = None
    skip_bad: bool = False
    limits: str | None = 'machine'
    limit_margin: float = 0.005
    signals: tuple[SignalSpec, ...] = ()

    def __post_init__(self) -> None:
        names = [sp.name for sp in self.signal_specs]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f'signals: {dup} given more than once (payload_topic is the signal payload)')
        if not self.dt > 0:
            raise ValueError(f'dt: must be > 0 [s], got {self.dt}')
        if not self.max_gap > self.dt:
            raise ValueError(f'max_gap: must be > dt = {self.dt} [s], got {self.max_gap}')
        if self.min_samples < 5:
            raise ValueError(f'min_samples: must be >= 5, got {self.min_samples}')
        if not 0.0 <= self.holdout <= 0.9:
            raise ValueError(f'holdout: must be in [0, 0.9], got {self.holdout}')
        if not self.limit_margin >= 0:
            raise ValueError(f'limit_margin: must be >= 0 [rad], got {self.limit_margin}')

    @property
    def signal_specs(self) -> tuple[SignalSpec, ...]:
        """Every signal to read: ``signals`` and the payload topic."""
        extra = (SignalSpec('payload', self.payload_topic, 'data'),) if self.payload_topic else ()
        return tuple(self.signals) + extra


@dataclass
class Segment:
    """A gap-free stretch of one recording on the model grid.

    Attributes:
        source: The bag.
        part: Number of the segment within the bag (0 when the bag has no gaps).
        t: Grid times (N,) [s] (header-stamp time base of the bag).
        q: Measured joint positions (N, 4) [rad].
        valve: Valve command in force during each step (N, 4) [counts].
        signals: Measured signals by name, each (N,) [its unit]: always ``time`` (since the start of the
            recording [s]), ``payload`` and the others when read.
        heldout: True: used for evaluation only.
        split: True: the bag gave several segments (the name then carries the part).
    """

    source: Path
    part: int
    t: np.ndarray
    q: np.ndarray
    valve: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    heldout: bool = False
    split: bool = False

    def __post_init__(self) -> None:
        if 'time' not in self.signals:
            self.signals = {**self.signals, 'time': self.t - self.t[0]}

    def __len__(self) -> int:
        return len(self.t)

    @property
    def payload(self) -> np.ndarray | None:
        """The payload signal (N,) [payload unit], or None."""
        return self.signals.get('payload')

    def cut(self, a: int, b: int, **changes) -> Segment:
        """Samples a..b-1 as a new segment (signals cut alike)."""
        return Segment(self.source, changes.get('part', self.part), self.t[a:b], self.q[a:b], self.valve[a:b],
                       {k: v[a:b] for k, v in self.signals.items()}, changes.get('heldout', self.heldout),
                       self.split)

    @property
    def name(self) -> str:
        """Bag name, with '#part' when the bag was split."""
        return f'{self.source.name}#{self.part}' if self.split else self.source.name

    def velocity(self, dt: float) -> np.ndarray:
        """Forward-difference velocities (N-1, 4) [rad/s]: the velocity caused by command n."""
        return np.diff(self.q, axis=0) / dt


@dataclass
class Dataset:
    """Checked recordings ready for fitting.

    Attributes:
        segments: All segments, fit and held-out.
        dt: Grid period [s].
        warnings: What was dropped or changed, one line each.
        notes: Other facts worth knowing (resampling, how the split was made).
        limits: Joint limits (lower (4,), upper (4,)) [rad] or None: free runs stop a joint there (as the
            virtual excavator does) and one-step samples within ``limit_margin`` of them are left out.
        limit_margin: See ``LoadOptions.limit_margin`` [rad].
        has_payload: Whether a payload series is available.
        signals: Names of the measured signals every segment carries (always 'time'), sorted.
        units: Unit of each signal (for reports).
    """

    segments: list[Segment]
    dt: float
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    limits: tuple[np.ndarray, np.ndarray] | None = None
    limit_margin: float = 0.005
    has_payload: bool = False
    signals: tuple[str, ...] = ('time',)
    units: dict[str, str] = field(default_factory=lambda: {'time': 's'})

    @property
    def fit(self) -> list[Segment]:
        """Segments used for fitting."""
        return [s for s in self.segments if not s.heldout]

    @property
    def heldout(self) -> list[Segment]:
        """Segments used for evaluation (the fit set if nothing is held out)."""
        held = [s for s in self.segments if s.heldout]
        return held or self.fit

    @property
    def sources(self) -> list[Path]:
        """The bags, in order."""
        out: list[Path] = []
        for s in self.segments:
            if s.source not in out:
                out.append(s.source)
        return out

    def samples(self, which: str = 'all') -> int:
        """Number of grid samples in 'all', 'fit' or 'heldout' segments."""
        segs = {'all': self.segments, 'fit': self.fit, 'heldout': self.heldout}[which]
        return int(sum(len(s) for s in segs))

    def summary(self) -> dict:
        """Counts for reports: bags, segments and samples of each set."""
        return {
            'bags': len(self.sources), 'segments': len(self.segments),
            'fit': {'segments': len(self.fit), 'samples': self.samples('fit'), 'names': [s.name for s in self.fit]},
            'heldout': {'segments': len(self.heldout), 'samples': self.samples('heldout'),
                        'names': [s.name for s in self.heldout]},
            'dt': self.dt, 'payload': self.has_payload, 'signals': {n: self.units.get(n, '') for n in self.signals},
            'warnings': list(self.warnings), 'notes': list(self.notes),
            'limits': None if self.limits is None else {j: [float(self.limits[0][i]), float(self.limits[1][i])]
                                                        for i, j in enumerate(JOINT_NAMES)},
        }

    def at_limit(self, seg: Segment) -> np.ndarray:
        """(N-1, 4) bool: one-step samples n whose q[n] or q[n+1] lies within ``limit_margin`` of a limit."""
        n = len(seg) - 1
        if self.limits is None:
            return np.zeros((n, 4), bool)
        lo, hi = self.limits
        near = (seg.q <= lo + self.limit_margin) | (seg.q >= hi - self.limit_margin)
        return near[:-1] | near[1:]

    def view(self, which: str = 'fit') -> SegmentSet:
        """The ``SegmentSet`` of the 'fit', 'heldout' or 'all' segments (made once, while they stay the same)."""
        segs = {'all': self.segments, 'fit': self.fit, 'heldout': self.heldout}[which]
        cache = self.__dict__.setdefault('_views', {})
        hit = cache.get(which)
        if hit is None or len(hit.segments) != len(segs) or any(a is not b for a, b in zip(hit.segments, segs)):
            hit = cache[which] = SegmentSet(self, segs)
        return hit


class SegmentSet:
    """Some segments of a ``Dataset``: what fits, metrics, residual analyses and reports take.

    The segments themselves (for free runs, with the data's joint limits) and their one-step data: per segment
    a ``FitData`` record and all of them stacked.

    Attributes:
        segments: The segments; dt: grid period [s]; limits: the ``Dataset``'s joint limits or None;
            has_payload: whether the data carry a payload.
        records: One ``FitData`` per segment (valve[n], q[n], qdot[n] = (q[n+1] - q[n]) / dt).
        y: Measured velocities (M, 4) [rad/s], all segments stacked.
        w: Weights (M, 4): 0 where a sample is left out (near a joint limit), else 1.
        valve: Commands (M, 4) [counts]; q: positions (M, 4) [rad]; payload: (M,) or None.
        signals: Every measured signal of the data by name, (M,) each (``Dataset.signals``); units: their units.
        t: Session time (M,) [s] (since the earliest segment's start).
        starts: Start index of each segment in the stacked arrays (len(records) + 1 entries).
    """

    def __init__(self, ds: Dataset, segments: Sequence[Segment]) -> None:
        if not segments:
            raise ValueError('no segments to fit or evaluate')
        self.dt = ds.dt
        self.limits = ds.limits
        self.has_payload = ds.has_payload
        self.units = dict(ds.units)
        self.segments = list(segments)
        self.records = []
        self._signals = []
        weights = []
        names = [n for n in ds.signals if n != 'payload']
        for s in segments:
            pl = None if s.payload is None else s.payload[:-1]
            rec = FitData(s.valve[:-1], s.velocity(ds.dt), s.q[:-1], pl, signals={n: s.signals[n][:-1] for n in names})
            self.records.append(rec)
            self._signals.append(Signals({'payload': np.zeros((len(rec.valve), 1)) if pl is None else pl[:, None],
                                          **{n: v[:, None] for n, v in rec.signals.items()}}))
            weights.append((~ds.at_limit(s)).astype(float))
        self.y = np.concatenate([r.qdot for r in self.records])
        self.w = np.concatenate(weights)
        self.valve = np.concatenate([r.valve for r in self.records])
        self.q = np.concatenate([r.q for r in self.records])
        self.payload = None if any(r.payload is None for r in self.records) else \
            np.concatenate([r.payload for r in self.records])
        self.signals = {n: np.concatenate([r.signals[n] for r in self.records]) for n in names}
        if self.payload is not None:
            self.signals = {'payload': self.payload, **self.signals}
        t_first = min(float(s.t[0]) for s in segments)
        self.t = np.concatenate([s.t[:-1] - t_first for s in segments])
        self.starts = np.cumsum([0] + [len(r.qdot) for r in self.records])
        self.n = len(self.y)

    def predict(self, model: ValveModel) -> np.ndarray:
        """One-step velocities (M, 4) [rad/s], each segment from the reset state."""
        out = [model.predict_velocity(r.valve, r.q, signals=sig) for r, sig in zip(self.records, self._signals)]
        return np.concatenate(out) if len(out) > 1 else out[0]

    def residual(self, model: ValveModel) -> np.ndarray:
        """Measured minus predicted velocity (M, 4) [rad/s] (unweighted)."""
        return self.y - self.predict(model)

    def rss(self, model: ValveModel) -> np.ndarray:
        """Weighted residual sum of squares per joint (4,) [(rad/s)^2]."""
        return np.sum(self.w * self.residual(model) ** 2, axis=0)

    def integrated(self, r: np.ndarray, cols: Sequence[int]) -> np.ndarray:
        """Position errors [rad] from one-step residuals ``r`` (M, len(cols)) [rad/s] of joints ``cols``.

        ``out[n] = dt * sum(r[k..n])``: the error of q[n+1] when the model's velocities are integrated from the
        measured position at the start of the run k (a segment start, or the sample after one left out near a
        joint limit); the positions the model's effects depend on are the measured ones.
        """
        w = self.w[:, cols] > 0
        rr = np.where(w, r, 0.0) * self.dt
        out = np.empty_like(rr)
        idx_all = np.arange(self.n)
        for k in range(rr.shape[1]):
            reset = ~w[:, k]
            reset[self.starts[:-1]] = True
            c = np.cumsum(rr[:, k])
            anchor = np.maximum.accumulate(np.where(reset, idx_all, 0))
            out[:, k] = c - (c - rr[:, k])[anchor]
        return out

    def speed(self) -> np.ndarray:
        """99th percentile of |measured velocity| per joint (4,) [rad/s]."""
        return np.array([np.percentile(np.abs(self.y[self.w[:, j] > 0, j]), 99) if np.any(self.w[:, j] > 0)
                         else 0.0 for j in range(4)])


def as_view(data: Dataset | SegmentSet, which: str) -> SegmentSet:
    """``data`` itself, or the ``which`` view of a ``Dataset`` ('fit' for fits, 'heldout' for scores)."""
    return data.view(which) if isinstance(data, Dataset) else data


# ---------------------------------------------------------------------------------------------------------
# one bag


def _timeline_warning(path: Path, series: bagio.Series, out: list[str]) -> None:
    """Add the duplicate count of bagio's timeline check (``bagio.clean_timeline``) to the warnings."""
    w = series.timeline.warning(path.name) if series.timeline is not None else None
    if w:
        out.append(w)


def _runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of the runs of True in a bool array."""
    d = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _read_topics(path: Path, options: LoadOptions, out: list[str]) -> dict[str, bagio.Series]:
    """The bag's topics, message types checked (bagio's timeline check: stamps going backwards are a
    ``BagError``, messages repeating the stamp before them are dropped and counted in ``out``)."""
    topics = [schema.JOINT_STATES, schema.VALVE_CMD] + [sp.topic for sp in options.signal_specs]
    series = bagio.read_bag(path, topics, require=[schema.JOINT_STATES, schema.VALVE_CMD])
    for topic, want in ((schema.JOINT_STATES, schema.JOINT_STATE_TYPE), (schema.VALVE_CMD, schema.VALVE_COMMAND_TYPE)):
        if series[topic].msgtype != want:
            raise bagio.BagError(path, f'expected {want}, found {series[topic].msgtype}', topic)
    return series


def _valve_commands(path: Path, vc: bagio.Series, out: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(stamps, values (M, 4)) of the valve commands; a value outside the valve range is a ``BagError``."""
    bad = ~((vc.values >= VALVE_MIN) & (vc.values <= VALVE_MAX))
    if bad.any():
        i, j = (int(x) for x in np.argwhere(bad)[0])
        raise bagio.BagError(path, f'{int(bad.any(axis=1).sum())} valve commands outside [{VALVE_MIN}, {VALVE_MAX}] '
                                   f'counts (first: message {i}, joint {JOINT_NAMES[j]} = {vc.values[i, j]:.0f})',
                             schema.VALVE_CMD)
    _timeline_warning(path, vc, out)
    return vc.stamps, vc.values


def _joint_states(path: Path, js: bagio.Series, out: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(stamps, positions (K, 4)) of the joint states, messages with non-finite positions dropped (warned)."""
    _timeline_warning(path, js, out)
    jt, jq = js.stamps, js.values
    finite = np.all(np.isfinite(jq), axis=1)
    if not finite.all():
        n_bad = int((~finite).sum())
        cols = [JOINT_NAMES[j] for j in range(4) if not np.isfinite(jq[:, j]).all()]
        out.append(f'{path.name} [{schema.JOINT_STATES}]: dropped {n_bad} of {len(jq)} messages '
                   f'({100 * n_bad / len(jq):.1f}%) with non-finite positions (joints {cols})')
        jt, jq = jt[finite], jq[finite]
    if len(jt) < 2:
        raise bagio.BagError(path, f'only {len(jt)} usable joint-state messages', schema.JOINT_STATES)
    return jt, jq


def _pieces(path: Path, jt: np.ndarray, options: LoadOptions, out: list[str], notes: list[str]
            ) -> list[tuple[int, int]]:
    """(start, stop) of the stretches of joint states (stamps ``jt`` from 0) without gaps longer than
    ``max_gap`` (each gap warned); a note when the joint states are not on the model grid."""
    dt = options.dt
    intervals = np.diff(jt)
    median = float(np.median(intervals))
    if abs(median - dt) > 0.01 * dt or np.mean(np.abs(intervals - median) > 0.05 * dt) > 0.01:
        notes.append(f'{path.name}: joint states at {1 / median:.1f} Hz (median interval {median * 1e3:.1f} ms) '
                     f'resampled onto the {1 / dt:g} Hz model grid')
    pieces = []
    starts = np.concatenate([[0], np.flatnonzero(intervals > options.max_gap) + 1, [len(jt)]])
    for a, b in zip(starts[:-1], starts[1:]):
        if b < len(jt) and a < b:
            gap = jt[b] - jt[b - 1]
            out.append(f'{path.name} [{schema.JOINT_STATES}]: {gap:.2f} s gap without joint states at '
                       f't = {jt[b - 1]:.2f} s (about {round(gap / dt) - 1} samples missing): '
                       f'recording split there')
        pieces.append((a, b))
    return pieces


def _field(msg, path: str):
    for part in path.split('.'):
        msg = getattr(msg, part)
    return msg


def _signal_series(path: Path, series: dict[str, bagio.Series], spec: SignalSpec, t_origin: float,
                   out: list[str]) -> tuple[np.ndarray, np.ndarray, str]:
    """(stamps from ``t_origin``, values, unit) of one signal; a missing or empty topic, a field that is not a
    number or a non-finite value is a ``BagError`` naming the bag, the topic and the field."""
    ss = series.get(spec.topic)
    if ss is None or len(ss) == 0:
        what = 'payload topic' if spec.name == 'payload' else f'signal {spec.name!r}: topic'
        raise bagio.BagError(path, f'{what} missing or empty (bag has: {sorted(series)})', spec.topic)
    if spec.name == 'payload' and ss.msgtype not in PAYLOAD_TYPES:
        raise bagio.BagError(path, f'payload topic must be one of {list(PAYLOAD_TYPES)}, found {ss.msgtype}',
                             spec.topic)
    default = SIGNAL_TYPES.get(ss.msgtype)
    fld = spec.field or (default[0] if default else None)
    if fld is None:
        raise bagio.BagError(path, f'signal {spec.name!r}: {ss.msgtype} has no default field (known types: '
                                   f'{sorted(SIGNAL_TYPES)}); name one: --signal {spec.name}={spec.topic}:FIELD',
                             spec.topic)
    try:
        values = np.array([float(_field(m, fld)) for m in ss.values])
    except (AttributeError, TypeError, ValueError) as exc:
        raise bagio.BagError(path, f'signal {spec.name!r}: field {fld!r} of {ss.msgtype} is not a number ({exc})',
                             spec.topic) from None
    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.argmax(bad))
        raise bagio.BagError(path, f'signal {spec.name!r}: {int(bad.sum())} non-finite values of field {fld!r} '
                                   f'(first: message {i} = {values[i]})', spec.topic)
    _timeline_warning(path, ss, out)
    unit = spec.unit or (default[1] if default and default[1] else 'payload unit' if spec.name == 'payload' else '')
    return ss.stamps - t_origin, values, unit


def _on_grid(path: Path, t: np.ndarray, q: np.ndarray, valves: tuple[np.ndarray, np.ndarray],
             signals: dict[str, tuple[np.ndarray, np.ndarray]], options: LoadOptions, out: list[str]
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """One gap-free stretch (joint-state stamps ``t``, positions ``q``) on the model grid: (grid, q, valve,
    signals, valid): the valve command in force at the middle of each step (zero-order hold) and the latest
    sample of each signal; ``valid`` is False where any is older than ``max_gap`` (the dropped samples warned)."""
    dt = options.dt
    t0, t1 = t[0], t[-1]
    n = int(math.floor((t1 - t0) / dt + 1e-6)) + 1
    grid = t0 + dt * np.arange(n)
    q = np.stack([np.interp(grid, t, q[:, j]) for j in range(4)], axis=1) if len(t) >= 2 else q.copy()
    vt, vv = valves
    mid = grid + 0.5 * dt
    k = np.searchsorted(vt, mid, side='right') - 1
    ok = (k >= 0) & (mid - vt[np.maximum(k, 0)] <= options.max_gap)
    valve = vv[np.maximum(k, 0)]
    valid = ok.copy()
    what = [f'{int((~ok).sum())} without a valve command within {options.max_gap} s'] if not ok.all() else []
    on_grid = {}
    for name, (st, sv) in signals.items():
        ks = np.searchsorted(st, grid + 1e-3 * dt, side='right') - 1
        s_ok = (ks >= 0) & (grid - st[np.maximum(ks, 0)] <= options.max_gap)
        on_grid[name] = sv[np.maximum(ks, 0)].astype(float)
        if name == 'payload' and np.any(on_grid[name][s_ok] < 0):
            raise bagio.BagError(path, 'payload values must be finite and >= 0', options.payload_topic)
        if not s_ok.all():
            what.append(f'{int((~s_ok).sum())} without a {name} value within {options.max_gap} s')
        valid &= s_ok
    if not valid.all():
        out.append(f'{path.name}: dropped {int((~valid).sum())} of {n} samples ({100 * (~valid).sum() / n:.1f}%) '
                   f'between t = {t0:.2f} and {t1:.2f} s: {", ".join(what)}')
    return grid, q, valve, on_grid, valid


def load_bag(path: str | Path, options: LoadOptions = LoadOptions(), out: list[str] | None = None,
             notes: list[str] | None = None, units: dict[str, str] | None = None) -> list[Segment]:
    """Read one bag into checked segments on the ``options.dt`` grid.

    Args:
        path: The bag directory.
        options: Reading options.
        out: List that collects warnings (what was dropped and how much).
        notes: List that collects notes (resampling).
        units: Dict that collects the unit of each signal.

    Raises:
        BagError: A topic is missing, joint names are wrong, stamps go backwards or values are out of range.
    """
    path = Path(path)
    out = [] if out is None else out
    notes = [] if notes is None else notes
    series = _read_topics(path, options, out)
    vt, vv = _valve_commands(path, series[schema.VALVE_CMD], out)
    jt, jq = _joint_states(path, series[schema.JOINT_STATES], out)
    t_origin = float(jt[0])
    jt = jt - t_origin
    pieces = _pieces(path, jt, options, out, notes)
    read = {sp.name: _signal_series(path, series, sp, t_origin, out) for sp in options.signal_specs}
    signals = {name: (st, sv) for name, (st, sv, _) in read.items()}
    if units is not None:
        units.update({name: unit for name, (_, _, unit) in read.items()})
    segments: list[Segment] = []
    dropped_short = 0
    for a, b in pieces:
        grid, q, valve, sig, valid = _on_grid(path, jt[a:b], jq[a:b], (vt - t_origin, vv), signals, options, out)
        for s, e in _runs(valid):
            if e - s < options.min_samples:
                dropped_short += e - s
                continue
            seg_sig = {'time': grid[s:e].copy(), **{k: v[s:e] for k, v in sig.items()}}
            segments.append(Segment(path, 0, grid[s:e] + t_origin, q[s:e], valve[s:e].astype(float), seg_sig))
    if dropped_short:
        out.append(f'{path.name}: dropped {dropped_short} samples in pieces shorter than {options.min_samples} '
                   f'samples ({options.min_samples * options.dt:.1f} s) between gaps')
    if not segments:
        raise bagio.BagError(path, f'no stretch of at least {options.min_samples} samples with both joint states and '
                                   f'valve commands')
    for i, s in enumerate(segments):
        s.part = i
        s.split = len(segments) > 1
    return segments


# ---------------------------------------------------------------------------------------------------------
# many bags


def _holdout_split(segments: list[Segment], fraction: float, notes: list[str], min_samples: int) -> list[Segment]:
    """Mark held-out segments: whole bags, evenly spread; one bag: its last part in time."""
    if fraction <= 0:
        notes.append('no held-out episodes (holdout = 0): metrics are on the fit data')
        return segments
    bags: list[Path] = []
    for s in segments:
        if s.source not in bags:
            bags.append(s.source)
    if len(bags) >= 2:
        n_hold = min(len(bags) - 1, max(1, int(round(fraction * len(bags)))))
        picks = {int(round(x)) for x in np.linspace(0, len(bags) - 1, n_hold + 2)[1:-1]}
        held = {bags[i] for i in picks}
        for s in segments:
            s.heldout = s.source in held
        notes.append(f'held out {len(held)} of {len(bags)} episodes: {", ".join(sorted(b.name for b in held))}')
        return segments
    # one bag: split its samples in time
    total = sum(len(s) for s in segments)
    cut_at = (1.0 - fraction) * total
    out: list[Segment] = []
    seen = 0
    for s in segments:
        if seen + len(s) <= cut_at:
            out.append(s)
        elif seen >= cut_at:
            s.heldout = True
            out.append(s)
        else:
            k = int(round(cut_at - seen))
            if k >= min_samples and len(s) - k >= min_samples:
                first = s.cut(0, k)
                second = s.cut(k, len(s), part=s.part + 1, heldout=True)
                out += [first, second]
            else:
                s.heldout = seen + len(s) / 2 >= cut_at
                out.append(s)
        seen += len(s)
    for i, s in enumerate(out):
        s.part = i
        s.split = len(out) > 1
    if not any(s.heldout for s in out) or all(s.heldout for s in out):
        for s in out:
            s.heldout = False
        notes.append('one recording too short to split: metrics are on the fit data')
    else:
        notes.append(f'one episode: the last {100 * fraction:.0f}% of its samples are held out')
    return out


def _limits(segments: Sequence[Segment], options: LoadOptions, warn: list[str], notes: list[str]
            ) -> tuple[np.ndarray, np.ndarray] | None:
    """Joint limits from the machine file; a joint whose data go beyond them gets no limit (warned)."""
    if options.limits is None:
        return None
    from exact.machine.params import load_excavator

    machine = load_excavator(None if options.limits == 'machine' else options.limits)
    lo = np.asarray(machine.joint_min, dtype=float).copy()
    hi = np.asarray(machine.joint_max, dtype=float).copy()
    q_all = np.concatenate([s.q for s in segments])
    q_lo, q_hi = q_all.min(axis=0), q_all.max(axis=0)
    for j, joint in enumerate(JOINT_NAMES):
        if q_lo[j] < lo[j] - 0.05 or q_hi[j] > hi[j] + 0.05:
            warn.append(f'{joint}: measured positions [{q_lo[j]:+.3f}, {q_hi[j]:+.3f}] rad go beyond the joint limits '
                        f'of {machine.name} [{lo[j]:+.3f}, {hi[j]:+.3f}] rad: limits ignored for this joint')
            lo[j], hi[j] = -np.inf, np.inf
    touched = [joint for j, joint in enumerate(JOINT_NAMES)
               if q_lo[j] <= lo[j] + options.limit_margin or q_hi[j] >= hi[j] - options.limit_margin]
    if touched:
        notes.append(f'joints reaching a limit of {machine.name}: {touched} (free runs stop there; one-step samples '
                     f'within {options.limit_margin} rad of a limit are left out of fits)')
    return lo, hi


def load_dataset(paths: str | Path | Iterable[str | Path], options: LoadOptions = LoadOptions()) -> Dataset:
    """Read bags (or directories of bags) into a checked, split ``Dataset``.

    Args:
        paths: Bags and/or directories of bags (several recordings at once).
        options: Reading options (grid, gaps, hold-out fraction, payload topic).

    Raises:
        BagError: A bag cannot be used (unless ``options.skip_bad``: then it is skipped with a warning).
    """
    warn: list[str] = []
    notes: list[str] = []
    units = {'time': 's'}
    segments: list[Segment] = []
    for p in bagio.bag_paths(paths):
        try:
            segs = load_bag(p, options, warn, notes, units)
        except bagio.BagError as exc:
            if not options.skip_bad:
                raise
            warn.append(f'skipped {p.name}: {exc.reason}' + (f' [{exc.topic}]' if exc.topic else ''))
            continue
        segments += segs
    if not segments:
        raise bagio.BagError(Path(str(paths)) if isinstance(paths, (str, Path)) else Path('.'),
                             'no usable recordings')
    segments = _holdout_split(segments, options.holdout, notes, options.min_samples)
    limits = _limits(segments, options, warn, notes)
    ds = _dataset(segments, options.dt, warn, notes, limits, options.limit_margin, units)
    for w in warn:
        warnings.warn(w, DataWarning, stacklevel=2)
    return ds


def _dataset(segments: list[Segment], dt: float, warn: list[str], notes: list[str], limits, margin: float,
             units: dict[str, str]) -> Dataset:
    """The ``Dataset``: the signals are those every segment carries."""
    names = set.intersection(*(set(s.signals) for s in segments))
    return Dataset(segments, dt, warn, notes, limits, margin, has_payload='payload' in names,
                   signals=tuple(sorted(names)), units={n: units.get(n, '') for n in sorted(names)})


def dataset_from_arrays(records: Sequence[tuple[np.ndarray, np.ndarray]], dt: float = CONTROL_PERIOD_S,
                        holdout: float = 0.25, payloads: Sequence[np.ndarray] | None = None,
                        name: str = 'array', limits: str | None = None,
                        signals: Sequence[dict[str, np.ndarray]] | None = None,
                        units: dict[str, str] | None = None) -> Dataset:
    """A ``Dataset`` from in-memory (valve (N, 4) [counts], q (N, 4) [rad]) pairs on the dt grid (no bag);
    ``signals``: per record the measured signals by name, each (N,)."""
    segments = []
    for i, (valve, q) in enumerate(records):
        valve = np.asarray(valve, dtype=float)
        q = np.asarray(q, dtype=float)
        if valve.ndim != 2 or valve.shape[1] != 4 or q.shape != valve.shape:
            raise ValueError(f'record {i}: valve and q must both be (N, 4), got {valve.shape} and {q.shape}')
        if not (np.all(np.isfinite(q)) and np.all((valve >= VALVE_MIN) & (valve <= VALVE_MAX))):
            raise ValueError(f'record {i}: non-finite positions or valve commands outside [0, 16380] counts')
        sig = {k: np.asarray(v, dtype=float) for k, v in (signals[i] if signals is not None else {}).items()}
        if payloads is not None:
            sig['payload'] = np.asarray(payloads[i], dtype=float)
        for k, v in sig.items():
            check_name(k, f'record {i}: signal')
            if v.shape != (len(q),) or not np.all(np.isfinite(v)):
                raise ValueError(f'record {i}: signal {k}: expected {len(q)} finite values, got shape {v.shape}')
        segments.append(Segment(Path(f'{name}_{i:03d}'), 0, dt * np.arange(len(q)), q, valve, sig))
    notes: list[str] = []
    warn: list[str] = []
    segments = _holdout_split(segments, holdout, notes, 5)
    opts = LoadOptions(dt=dt, limits=limits)
    return _dataset(segments, dt, warn, notes, _limits(segments, opts, warn, notes), opts.limit_margin,
                    {'time': 's', 'payload': 'payload unit', **(units or {})})
