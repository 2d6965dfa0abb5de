"""Bus logging (candump ``.log``, Vector ``.blf``/``.asc`` via python-can) and offline validation.

``FrameLogger`` writes every frame the bridge sends or receives; ``validate_log`` reads a recording
back and reports every ValveCommand frame that breaks the rules the bridge must keep: CRC/range/
counter failures, values outside the envelope, a deviation from neutral that grows faster than the
slew limit, and a non-neutral command left without refresh for longer than the watchdog timeout.

Command line: ``python -m exact.bridge.canlog LOG [--config safety.yaml [--section KEY]] [--dbc FILE]``
prints the report and exits 1 when there are violations.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import can

from exact.bridge.codec import COUNTER_MODULO, ValveCodec, ValveFrame
from exact.bridge.safety import SafetyConfig
from exact.config import ConfigError, load_dataclass
from exact.constants import JOINT_NAMES, NEUTRAL

#: Log formats supported for writing and reading (python-can chooses the writer/reader by suffix).
LOG_SUFFIXES: tuple[str, ...] = ('.log', '.blf', '.asc')


def _check_suffix(path: Path) -> None:
    if path.suffix.lower() not in LOG_SUFFIXES:
        raise ValueError(f'{path}: unsupported CAN log format {path.suffix!r}; use one of {LOG_SUFFIXES}')


class FrameLogger:
    """Write CAN frames to a candump (``.log``), BLF (``.blf``) or ASC (``.asc``) file.

    Use as a context manager or call ``close()``; the file may be incomplete before that (buffering).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        _check_suffix(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = can.Logger(str(self.path))
        self._blf = self.path.suffix.lower() == '.blf'
        self.frames = 0
        #: frames that could not be written (full disk, writer error): counted, never raised into the bridge
        self.write_errors = 0
        self.last_error = ''

    def log(self, msg: can.Message) -> None:
        """Append one frame (its own timestamp is written). A write failure is counted, not raised: logging
        must never stop the safety loop that calls it."""
        if self._blf and not isinstance(msg.channel, int):
            # python-can's BLF writer reads a channel number out of the channel name's trailing digits and fails
            # on large ones (e.g. a virtual channel 'bus2110368'): log such frames on channel 0
            msg = can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id,
                              is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                              is_error_frame=msg.is_error_frame, dlc=msg.dlc, data=msg.data, channel=0,
                              is_rx=msg.is_rx)
        try:
            self._writer.on_message_received(msg)
        except Exception as exc:  # noqa: BLE001 - any writer failure is reported through the counters
            self.write_errors += 1
            self.last_error = f'{type(exc).__name__}: {exc}'
            return
        self.frames += 1

    def close(self) -> None:
        self._writer.stop()

    def __enter__(self) -> FrameLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_log(path: str | Path) -> Iterator[can.Message]:
    """Frames of a ``.log``/``.blf``/``.asc`` recording, in file order."""
    path = Path(path)
    _check_suffix(path)
    if not path.is_file():
        raise FileNotFoundError(f'{path}: CAN log not found')
    with can.LogReader(str(path)) as reader:
        yield from reader


@dataclass(frozen=True)
class Violation:
    """One rule broken in a recording.

    Attributes:
        index: position of the frame in the file (0-based, all frames counted).
        timestamp: the frame's timestamp [s].
        kind: ``'decode:<reason>'`` (codec reject reason), ``'envelope'``, ``'slew'`` or ``'stale_gap'``.
        detail: what exactly, with the joint and numbers.
    """

    index: int
    timestamp: float
    kind: str
    detail: str


@dataclass
class LogReport:
    """Result of ``validate_log``."""

    path: Path
    frames: int = 0
    valve_frames: int = 0
    rc_frames: int = 0
    rc_status_frames: int = 0
    heartbeat_frames: int = 0
    other_frames: int = 0  # ids not in the DBC (other traffic on a shared bus)
    counter_skips: int = 0  # frames missing between two ValveCommand frames (counter jumps)
    other_decode_errors: dict[str, int] = field(default_factory=dict)  # 'rc:checksum': n (not violations)
    violations: list[Violation] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.violations

    def summary(self) -> str:
        kinds: dict[str, int] = {}
        for v in self.violations:
            kinds[v.kind] = kinds.get(v.kind, 0) + 1
        return (
            f'{self.path}: {self.frames} frames ({self.valve_frames} valve, {self.rc_frames} rc, '
            f'{self.heartbeat_frames} heartbeat, {self.other_frames} other), {self.counter_skips} counter skips, '
            f'{len(self.violations)} violations {kinds if kinds else ""}'.rstrip()
        )


def validate_log(path: str | Path, config: SafetyConfig | None = None, codec: ValveCodec | None = None) -> LogReport:
    """Check every ValveCommand frame of a recording against the safety rules.

    Rules: each frame decodes (CRC, range, counter not repeated); values inside the envelope; per joint
    the deviation from neutral grows by at most ``k * max_step(control_period_s)`` between consecutive
    frames, ``k`` the counter difference (frames lost in the log); a jump across neutral counts from
    neutral; a non-neutral frame must be followed by the next frame within ``watchdog_timeout_s``
    (otherwise ``'stale_gap'``; after such a gap the next frame is checked as a start from neutral).
    The first frame is checked as a start from neutral.

    Args:
        path: ``.log`` (candump), ``.blf`` or ``.asc`` file.
        config: safety configuration the bridge ran with (default ``SafetyConfig()``).
        codec: codec of the DBC (default: repository DBC); its counters are reset first.
    """
    config = config if config is not None else SafetyConfig()
    codec = codec if codec is not None else ValveCodec()
    codec.reset_counters()
    report = LogReport(Path(path))
    step = config.max_step(config.control_period_s)
    lo, hi = config.envelope_min, config.envelope_max
    prev: tuple[int, ...] | None = None
    prev_time = 0.0
    prev_counter = 0
    for index, msg in enumerate(read_log(path)):
        report.frames += 1
        kind = codec.kind_of(msg.arbitration_id) if msg.is_extended_id else None
        if kind is None:
            report.other_frames += 1
            continue
        frame = codec.decode(msg)
        if kind in ('rc', 'rc_status'):
            report.rc_frames += kind == 'rc'
            report.rc_status_frames += kind == 'rc_status'
        elif kind == 'heartbeat':
            report.heartbeat_frames += 1
        else:
            report.valve_frames += 1
        if frame is None:
            reason = codec.last_reason or 'unknown'
            if kind == 'valve':
                report.violations.append(Violation(index, msg.timestamp, f'decode:{reason}', codec.last_error or ''))
            else:
                key = f'{kind}:{reason}'
                report.other_decode_errors[key] = report.other_decode_errors.get(key, 0) + 1
            continue
        if not isinstance(frame, ValveFrame) or frame.kind != 'valve':
            continue
        t = frame.timestamp
        k = 1
        if prev is not None:
            k = (frame.counter - prev_counter) % COUNTER_MODULO or COUNTER_MODULO
            report.counter_skips += k - 1
            gap = t - prev_time
            if gap > config.watchdog_timeout_s:
                if any(p != NEUTRAL for p in prev):
                    report.violations.append(Violation(
                        index, t, 'stale_gap',
                        f'non-neutral command {list(prev)} not refreshed for {gap:.3f} s '
                        f'(watchdog {config.watchdog_timeout_s} s)',
                    ))
                prev = None
        base = prev if prev is not None else (NEUTRAL,) * 4
        for j, name in enumerate(JOINT_NAMES):
            v = frame.values[j]
            if not lo[j] <= v <= hi[j]:
                report.violations.append(Violation(index, t, 'envelope', f'{name}: {v} outside {lo[j]}..{hi[j]}'))
            dv, dp = v - NEUTRAL, base[j] - NEUTRAL
            same_side = (dv > 0 and dp > 0) or (dv < 0 and dp < 0)
            allowed = (abs(dp) if same_side else 0) + k * step[j]
            if abs(dv) > allowed:
                report.violations.append(Violation(
                    index, t, 'slew',
                    f'{name}: {base[j]} -> {v}: |dev| {abs(dv)} > allowed {allowed} ({k} cycle(s) of {step[j]})',
                ))
        prev = frame.values
        prev_time = t
        prev_counter = frame.counter
    return report


def main(argv: list[str] | None = None) -> int:
    """Validate recordings from the command line; exit status 1 when a file has violations."""
    parser = argparse.ArgumentParser(prog='python -m exact.bridge.canlog', description=__doc__.splitlines()[0])
    parser.add_argument('logs', nargs='+', type=Path, help='.log (candump), .blf or .asc recordings')
    parser.add_argument('--config', type=Path, help='YAML file with the SafetyConfig fields')
    parser.add_argument('--section', help='top-level key of the SafetyConfig mapping in --config')
    parser.add_argument('--dbc', type=Path, help='DBC file (default: params/can/exact_excavator.dbc)')
    parser.add_argument('--max-print', type=int, default=20, help='violations printed per file')
    args = parser.parse_args(argv)
    try:
        config = load_dataclass(SafetyConfig, args.config, args.section) if args.config else SafetyConfig()
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    codec = ValveCodec(args.dbc)
    status = 0
    for path in args.logs:
        report = validate_log(path, config, codec)
        print(report.summary())
        for v in report.violations[: args.max_print]:
            print(f'  #{v.index} t={v.timestamp:.6f} {v.kind}: {v.detail}')
        if not report.ok:
            status = 1
    return status


if __name__ == '__main__':
    sys.exit(main())
