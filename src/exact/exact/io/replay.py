"""Sensor frames of a recorded episode, indexed by control step: the replay half of the paper's pretesting.

Offline pretesting (ExACT) drives the simulated joints with the policy while the images come from a recorded
episode. Step ``k`` of the replay is the bag's ``k``-th joint state (stamp ``t[k]``); the frame of a sensor topic
at step ``k`` is its message nearest in header stamp to ``t[k]`` within ``tolerance`` (none: that topic has no
frame at that step, e.g. a 0.5 Hz point cloud). After the bag's last step the last step's frames repeat.

Frames are raw CDR bytes (:class:`exact.io.rawbag.RawMessage`), read forward through the bag as the steps
advance, so long episodes with full-size images are never held in memory.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from exact.data import bagio, schema
from exact.data.bagio import BagError
from exact.io.rawbag import RawMessage, bag_types, iter_raw

#: topics replayed by default: what the policy sees
DEFAULT_TOPICS: tuple[str, ...] = (schema.CAMERA_FRONT, schema.ELEVATION_DIG, schema.ELEVATION_DUMP)


class _Cursor:
    """Forward reader of one topic: message ``i`` in bag order (a step back restarts the reader)."""

    def __init__(self, path: Path, topic: str) -> None:
        self.path, self.topic = path, topic
        self._restart()

    def _restart(self) -> None:
        self._it: Iterator[RawMessage] = iter_raw(self.path, [self.topic])
        self._pos = -1
        self._current: RawMessage | None = None

    def get(self, i: int) -> RawMessage:
        if i < self._pos:
            self._restart()
        while self._pos < i:
            try:
                self._current = next(self._it)
            except StopIteration:
                raise BagError(self.path, f'message {i} missing (bag changed while replaying?)', self.topic) from None
            self._pos += 1
        assert self._current is not None
        return self._current


class ReplaySensors:
    """Step-indexed sensor frames of one episode bag.

    Args:
        bag: the recorded episode (schema bag with ``/excavator/joint_states``).
        topics: sensor topics to replay; those the bag lacks are listed in ``missing`` (at least one must exist).
        tolerance: largest stamp distance of a frame from its step [s].

    Attributes:
        t: (N,) header stamps of the bag's joint states, the replay's steps [s].
        first_joints: (4,) the first recorded joint positions [rad].
        types: replayed topic -> message type.
        missing: requested topics the bag does not have.
        unmatched: topic -> number of steps without a frame within tolerance.
    """

    def __init__(self, bag: str | Path, topics: Iterable[str] = DEFAULT_TOPICS, tolerance: float = 0.05) -> None:
        self.path = Path(bag)
        if not tolerance > 0:
            raise ValueError(f'tolerance must be > 0 [s], got {tolerance}')
        js = bagio.read_bag(self.path, [schema.JOINT_STATES], require=[schema.JOINT_STATES])[schema.JOINT_STATES]
        self.t: np.ndarray = js.stamps
        self.first_joints: np.ndarray = js.values[0].copy()
        present = bag_types(self.path)
        topics = list(dict.fromkeys(topics))
        self.missing = [t for t in topics if t not in present]
        self.types = {t: present[t] for t in topics if t in present}
        if not self.types:
            raise BagError(self.path, f'none of the replay topics {topics} is in the bag (it has: {sorted(present)})')
        stamps: dict[str, list[float]] = {t: [] for t in self.types}
        for m in iter_raw(self.path, self.types):
            stamps[m.topic].append((m.stamp_ns if m.stamp_ns is not None else m.log_time_ns) * 1e-9)
        self._index = {t: bagio.align_indices(self.t, np.array(s), tolerance) for t, s in stamps.items()}
        self.unmatched = {t: int((idx < 0).sum()) for t, idx in self._index.items()}
        self._cursors = {t: _Cursor(self.path, t) for t in self.types}

    @property
    def steps(self) -> int:
        """Number of recorded steps."""
        return len(self.t)

    def frames(self, step: int) -> dict[str, RawMessage]:
        """Topic -> frame of ``step`` (steps past the end give the last step's frames)."""
        if step < 0:
            raise ValueError(f'step must be >= 0, got {step}')
        k = min(step, self.steps - 1)
        out = {}
        for topic, idx in self._index.items():
            if idx[k] >= 0:
                out[topic] = self._cursors[topic].get(int(idx[k]))
        return out
