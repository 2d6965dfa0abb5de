"""Bags as raw CDR messages: stream them without deserialising, and lay them on a playback timeline.

A message's header stamp is read from its bytes: every schema type starts with ``std_msgs/Header``, whose
stamp (int32 sec, uint32 nanosec) follows the 4-byte CDR encapsulation header. Types without a header have
``stamp_ns = None``. The bytes go to rclpy unchanged (``Publisher.publish(bytes)``, ``deserialize_message``).
"""

from __future__ import annotations

import contextlib
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from exact.data.bagio import BagError, bag_topics, stored_messages
from exact.data.msgdefs import typestore

TIMINGS = ('log', 'stamp')


@dataclass(frozen=True)
class RawMessage:
    """One message as stored: topic, type, log time [ns], header stamp [ns] (None: no header), CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    stamp_ns: int | None
    data: bytes


def has_header(msgtype: str) -> bool:
    """Whether ``msgtype``'s first field is a ``std_msgs/Header`` named ``header``."""
    fields = typestore().fielddefs.get(msgtype)
    if not fields or not fields[1]:
        return False
    name, (_, sub) = fields[1][0]
    return name == 'header' and sub == 'std_msgs/msg/Header'


def header_stamp_ns(data: bytes | memoryview, where: str = 'message') -> int:
    """Header stamp [ns] of a CDR message whose first field is a ``std_msgs/Header``."""
    raw = bytes(data[:12])
    if len(raw) < 12 or raw[0] != 0 or raw[1] not in (0, 1):
        raise ValueError(f'{where}: not a plain CDR message with a header ({len(data)} bytes, '
                         f'encapsulation {raw[:4].hex()})')
    sec, nanosec = struct.unpack('<iI' if raw[1] == 1 else '>iI', raw[4:12])
    return sec * 1_000_000_000 + nanosec


def bag_types(path: str | Path) -> dict[str, str]:
    """topic -> message type of a bag (as its storage files record them: ``exact.data.bagio.bag_topics``)."""
    return {topic: msgtype for topic, (msgtype, _) in bag_topics(path).items()}


def iter_raw(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """The messages of ``topics`` (None: all) in log-time order, as stored (streamed, nothing kept)."""
    path = Path(path)
    headed: dict[str, bool] = {}
    with contextlib.closing(stored_messages(path, topics)) as stored:
        for conn, log_time, raw in stored:
            if conn.msgtype not in headed:
                headed[conn.msgtype] = has_header(conn.msgtype)
            try:
                stamp = header_stamp_ns(raw, f'{path} [{conn.topic}] at {log_time} ns') if headed[conn.msgtype] \
                    else None
            except ValueError as exc:
                raise BagError(path, str(exc), conn.topic) from exc
            yield RawMessage(conn.topic, conn.msgtype, int(log_time), stamp, bytes(raw))


class Playback:
    """A bag's messages on its recorded timeline, for a player.

    Iterating yields ``(time_ns, message)`` in the bag's (log-time) order, ``time_ns`` being the message's log
    time (``timing='log'``) or its header stamp (``timing='stamp'``; the log time for types without a header).
    With 'stamp' the order stays the bag's: a message stamped earlier than its predecessor is due at once.

    Args:
        path: the bag.
        topics: topics to play (empty: all); each must be in the bag.
        timing: 'log' or 'stamp'.
    """

    def __init__(self, path: str | Path, topics: Iterable[str] = (), timing: str = 'log') -> None:
        self.path = Path(path)
        if timing not in TIMINGS:
            raise ValueError(f'timing: {timing!r} is not one of {list(TIMINGS)}')
        self.timing = timing
        stored = bag_topics(self.path)
        types = {t: msgtype for t, (msgtype, _) in stored.items()}
        topics = list(topics)
        missing = [t for t in topics if t not in types]
        if missing:
            raise BagError(self.path, f'topic(s) {missing} not in the bag (it has: {sorted(types)})')
        #: topic -> message type of what is played
        self.types: dict[str, str] = {t: types[t] for t in (topics or types)}
        for topic, msgtype in self.types.items():
            if msgtype not in typestore().fielddefs:
                raise BagError(self.path, f'message type {msgtype} is unknown to the exact typestore', topic)
        #: messages to play, as the storage files count them
        self.message_count = sum(stored[t][1] for t in self.types)

    def time_of(self, msg: RawMessage) -> int:
        """The message's time on the playback timeline [ns]."""
        if self.timing == 'stamp' and msg.stamp_ns is not None:
            return msg.stamp_ns
        return msg.log_time_ns

    def __iter__(self) -> Iterator[tuple[int, RawMessage]]:
        for msg in iter_raw(self.path, self.types):
            yield self.time_of(msg), msg
