"""Recording that survives a killed recorder: MCAP chunks closed and flushed every period, and recovery.

An MCAP file is only readable with its footer and summary, and the bag's ``metadata.yaml`` is written at close:
a recorder killed with SIGKILL leaves a bag nobody can open. rosbags has no append mode, and a sequence of
short split bags would break "one bag per episode". So :class:`StreamingBagWriter` writes the normal MCAP bag
of the schema, but :meth:`~StreamingBagWriter.flush` (the recorder calls it every ``flush_period_s``) closes
the pending MCAP chunk and hands it to the operating system. After a kill the file is a valid MCAP prefix:
magic, header and a run of complete chunks (each holding its schema/channel records before its messages),
then at most one truncated record. :func:`recover_bag` scans that prefix (plain MCAP record parsing, no
summary needed), drops the truncated tail and writes a normal bag in its place with the same messages and
log times, so a kill loses at most the last flush period (plus the chunk being written at that instant).
A clean close (SIGINT/SIGTERM in the recorder) finalises the bag as usual and needs no recovery.

Command line: ``python -m exact.io.recording recover BAG [--keep-partial]``.

The flush relies on the internals of rosbags' ``McapWriter`` (``chunk``, ``close_chunk``, ``bio``) of the
pinned rosbags 0.11.x; :class:`StreamingBagWriter` checks them when it opens and fails clearly if they change.
"""

from __future__ import annotations

import argparse
import os
import shutil
import struct
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import BinaryIO

from exact.data import schema
from exact.data.bagio import BagError, BagWriter
from exact.data.msgdefs import typestore

MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06


def parse_topics(entries: Iterable[str]) -> dict[str, str]:
    """Topics to record: each entry a schema topic (its type from ``schema.TOPICS``) or ``'/topic=pkg/msg/Type'``.

    Returns topic -> message type; ValueError naming the entry if a topic is malformed, duplicated, not in
    the schema without a type, or of a type the exact typestore does not know.
    """
    out: dict[str, str] = {}
    known = typestore().fielddefs
    for entry in entries:
        topic, sep, msgtype = str(entry).partition('=')
        topic, msgtype = topic.strip(), msgtype.strip()
        if not topic.startswith('/') or len(topic) < 2:
            raise ValueError(f'topic {entry!r}: must be an absolute topic name (/...), optionally =pkg/msg/Type')
        if not sep:
            if topic not in schema.TOPICS:
                raise ValueError(f'topic {entry!r}: not a schema topic; give its type as {topic}=pkg/msg/Type')
            msgtype = schema.TOPICS[topic]
        if msgtype not in known:
            raise ValueError(f'topic {entry!r}: message type {msgtype!r} is unknown (use pkg/msg/Type of ROS 2 '
                             'Jazzy or exact_msgs)')
        if topic in out:
            raise ValueError(f'topic {topic!r} is listed twice')
        out[topic] = msgtype
    return out


class StreamingBagWriter(BagWriter):
    """A :class:`BagWriter` whose file holds everything written up to the last :meth:`flush` (see the module)."""

    def __init__(self, path: str | Path, overwrite: bool = False, fsync: bool = False) -> None:
        super().__init__(path, overwrite=overwrite)
        storage = self._writer.storage
        if not all(hasattr(storage, a) for a in ('chunk', 'close_chunk', 'bio')) or not hasattr(storage.chunk, 'msgs'):
            self.close()
            raise RuntimeError('rosbags McapWriter has no chunk/close_chunk/bio: this rosbags version is not '
                               'supported by StreamingBagWriter (pinned: rosbags 0.11.x)')
        self.fsync = bool(fsync)
        #: number of flushes that wrote a chunk
        self.chunks_flushed = 0

    @property
    def mcap_path(self) -> Path:
        """The MCAP file being written."""
        return self.path / f'{self.path.name}.mcap'

    def flush(self) -> bool:
        """Close the pending chunk if it holds messages and push the file to the OS; True if a chunk was written.

        With ``fsync`` the data also reaches the disk (survives a power loss, not only a killed process).
        """
        if self._writer is None:
            return False
        storage = self._writer.storage
        wrote = bool(storage.chunk.msgs)
        if wrote:
            storage.close_chunk()
            self.chunks_flushed += 1
        storage.bio.flush()
        if self.fsync and wrote:
            os.fsync(storage.bio.fileno())
        return wrote


# ----------------------------------------------------------------------------------------------------------
# recovery


@dataclass
class RecoveryReport:
    """What :func:`recover_bag` found and wrote."""

    bag: Path  #: the recovered bag (same path as the unfinished one)
    source: Path  #: the unfinished MCAP file that was scanned
    counts: dict[str, int] = field(default_factory=dict)  #: messages recovered per topic
    first_log_ns: int | None = None  #: log time of the first recovered message [ns]
    last_log_ns: int | None = None  #: log time of the last recovered message [ns]
    chunks: int = 0  #: complete chunks read
    scanned_bytes: int = 0  #: bytes of complete records
    discarded_bytes: int = 0  #: truncated tail that was dropped
    had_footer: bool = False  #: the file was complete (only metadata.yaml was missing)
    partial: Path | None = None  #: where the unfinished bag was kept (keep_partial), else None

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    def summary(self) -> str:
        span = '' if self.first_log_ns is None else f', log times {self.first_log_ns} .. {self.last_log_ns} ns'
        return (f'{self.bag}: {self.messages} messages recovered from {self.chunks} chunks{span}; '
                f'{self.discarded_bytes} truncated bytes dropped'
                + (' (file was complete)' if self.had_footer else '')
                + ''.join(f'\n  {t}: {n}' for t, n in sorted(self.counts.items())))


class _Truncated(Exception):
    pass


def _take(bio: BinaryIO, n: int) -> bytes:
    data = bio.read(n)
    if len(data) != n:
        raise _Truncated
    return data


def _u16(b: BinaryIO) -> int:
    return struct.unpack('<H', _take(b, 2))[0]


def _u32(b: BinaryIO) -> int:
    return struct.unpack('<I', _take(b, 4))[0]


def _u64(b: BinaryIO) -> int:
    return struct.unpack('<Q', _take(b, 8))[0]


def _str(b: BinaryIO) -> str:
    return _take(b, _u32(b)).decode('utf8')


class _Scanner:
    """Records of a possibly truncated MCAP file, in file order (chunks opened)."""

    def __init__(self, file: Path) -> None:
        self.file = file
        self.schemas: dict[int, str] = {}  # id -> schema name (the message type)
        self.channels: dict[int, tuple[str, int]] = {}  # id -> (topic, schema id)
        self.chunks = 0
        self.good_bytes = 0
        self.had_footer = False
        self.discarded = 0

    def _records(self, bio: BinaryIO, end: int | None) -> Iterator[tuple[int, bytes]]:
        """(opcode, content) of the complete records of ``bio`` (stops at a truncated one)."""
        while end is None or bio.tell() < end:
            head = bio.read(9)
            if not head:
                return
            if len(head) < 9:
                raise _Truncated
            op, length = head[0], struct.unpack('<Q', head[1:])[0]
            yield op, _take(bio, length)

    def messages(self) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, message type, log time [ns], CDR bytes) of every complete message."""
        size = self.file.stat().st_size
        with self.file.open('rb') as f:
            if f.read(8) != MCAP_MAGIC:
                raise BagError(self.file, 'not an MCAP file (bad magic)')
            self.good_bytes = 8
            try:
                for op, content in self._records(f, None):
                    if op == _OP_CHUNK:
                        yield from self._chunk(content)
                        self.chunks += 1
                    elif op == _OP_FOOTER:
                        self.had_footer = True
                    else:
                        yield from self._record(op, content)
                    self.good_bytes = f.tell()
                    if self.had_footer:
                        break
            except _Truncated:
                pass
        self.discarded = size - self.good_bytes

    def _chunk(self, content: bytes) -> Iterator[tuple[str, str, int, bytes]]:
        b = BytesIO(content)
        _u64(b), _u64(b)  # message start / end time
        uncompressed_size = _u64(b)
        crc = _u32(b)
        compression = _str(b)
        data = _take(b, _u64(b))
        if compression:
            from rosbags.rosbag2.storage_mcap import decompress  # zstd/lz4 as rosbags reads them
            data = decompress(data, compression, uncompressed_size, crc)
        inner = BytesIO(data)
        try:
            for op, rec in self._records(inner, len(data)):
                yield from self._record(op, rec)
        except _Truncated:
            raise BagError(self.file, f'corrupt chunk {self.chunks}: a record overruns the chunk') from None

    def _record(self, op: int, content: bytes) -> Iterator[tuple[str, str, int, bytes]]:
        b = BytesIO(content)
        if op == _OP_SCHEMA:
            sid = _u16(b)
            self.schemas[sid] = _str(b)
        elif op == _OP_CHANNEL:
            cid, sid = _u16(b), _u16(b)
            self.channels[cid] = (_str(b), sid)
        elif op == _OP_MESSAGE:
            cid = _u16(b)
            _u32(b)  # sequence
            log_time = _u64(b)
            _u64(b)  # publish time
            if cid not in self.channels:
                raise BagError(self.file, f'message on channel {cid} before its channel record')
            topic, sid = self.channels[cid]
            if sid not in self.schemas:
                raise BagError(self.file, f'channel {cid} refers to schema {sid}, not defined before it', topic)
            yield topic, self.schemas[sid], log_time, content[22:]


def unfinished_mcap(path: str | Path) -> Path | None:
    """The MCAP file of an unfinished recording at ``path`` (a bag folder without metadata.yaml), else None."""
    path = Path(path)
    if not path.is_dir() or (path / 'metadata.yaml').is_file():
        return None
    files = sorted(path.glob('*.mcap'))
    return files[0] if len(files) == 1 else None


def recover_bag(path: str | Path, keep_partial: bool = False) -> RecoveryReport:
    """Turn the unfinished recording at ``path`` into a normal bag at the same path (see the module docstring).

    The new bag is written beside it first; only then is the unfinished one replaced (kept as
    ``<path>.partial`` with ``keep_partial``), so a failed recovery leaves it untouched.
    """
    path = Path(path)
    if (path / 'metadata.yaml').is_file():
        raise BagError(path, 'is a finished bag (metadata.yaml exists): nothing to recover')
    if not path.is_dir():
        raise BagError(path, 'no such bag folder')
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(path, f'expected one .mcap file in an unfinished recording, found {[f.name for f in files]}')
    partial = path.parent / f'{path.name}.partial'
    if keep_partial and partial.exists():
        raise BagError(partial, 'exists already: move it away to keep this partial recording')
    work = path.parent / f'.{path.name}.recovering'
    if work.exists():
        shutil.rmtree(work)  # left by a failed recovery
    work.mkdir()
    scanner = _Scanner(files[0])
    report = RecoveryReport(bag=path, source=files[0])
    try:
        with BagWriter(work / path.name) as out:
            for topic, msgtype, log_time, data in scanner.messages():
                out.write_raw(topic, msgtype, data, log_time)
                report.counts[topic] = report.counts.get(topic, 0) + 1
                report.first_log_ns = log_time if report.first_log_ns is None else report.first_log_ns
                report.last_log_ns = log_time
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    report.chunks, report.scanned_bytes = scanner.chunks, scanner.good_bytes
    report.discarded_bytes, report.had_footer = scanner.discarded, scanner.had_footer
    path.rename(partial if keep_partial else work / 'unfinished')
    (work / path.name).rename(path)
    if keep_partial:
        report.partial = partial
    shutil.rmtree(work)
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m exact.io.recording',
                                     description='Recover a recording whose recorder was killed.')
    sub = parser.add_subparsers(dest='command', required=True)
    rec = sub.add_parser('recover', help='rebuild the bag from its unfinished MCAP file')
    rec.add_argument('bag', type=Path)
    rec.add_argument('--keep-partial', action='store_true', help='keep the unfinished bag as BAG.partial')
    args = parser.parse_args(argv)
    try:
        report = recover_bag(args.bag, keep_partial=args.keep_partial)
    except BagError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    print(report.summary())
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
