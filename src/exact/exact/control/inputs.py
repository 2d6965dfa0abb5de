"""Validation of the policy's inputs before they reach the model: joint positions and camera/elevation images.

The onboard policy must never fail on what arrives on its topics. Each check here either returns the input in
the form the policy takes ((4,) float64 joints in :data:`exact.constants.JOINT_NAMES` order; an H x W x 3 uint8
RGB image) or raises :class:`InputRefused`, whose ``reason`` is one of :data:`REASONS`, a fixed set the node
counts and reports (:class:`RefusalLog`). A refused input is treated like a stale one: the hold action until a
good one arrives.

    q = check_joints(msg.name, msg.position)                     # InputRefused('joints_non_finite', ...)
    rgb = decode_checked(msg, height=96, width=128)              # InputRefused('image_size', ...)

Messages are read duck-typed (``name``/``position``; ``height``/``width``/``encoding``/``step``/``data`` or
``format``/``data``) so nothing here imports ROS.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from exact.constants import JOINT_NAMES
from exact.data.bagio import decode_image

#: Every reason an input can be refused for.
REASONS: tuple[str, ...] = (
    'joints_names',  # the names do not hold each of the 4 joints exactly once (empty, missing, duplicated)
    'joints_count',  # not one position per name (e.g. 3 positions, or none, for 4 names)
    'joints_non_finite',  # a joint position is NaN or inf
    'image_empty',  # 0 x 0 (or 0-byte) image
    'image_undecodable',  # compressed bytes that do not decode, too few bytes for the size, unknown encoding
    'image_channels',  # not 3 colour channels (mono, RGBA, depth encodings, an H x W array...)
    'image_dtype',  # not uint8
    'image_size',  # not the policy's height x width, and resizing is not allowed
)

#: Channels of the raw sensor_msgs/Image encodings other than rgb8 / bgr8 (all refused: 'image_channels').
OTHER_ENCODINGS: dict[str, int] = {
    'mono8': 1, 'mono16': 1, 'rgba8': 4, 'bgra8': 4, 'rgb16': 3, 'bgr16': 3, 'rgba16': 4, 'bgra16': 4,
    '8UC1': 1, '8UC2': 2, '8UC4': 4, '16UC1': 1, '16SC1': 1, '32FC1': 1, '32FC3': 3, '64FC1': 1,
}


class InputRefused(ValueError):
    """An input the policy must not use; ``reason`` is one of :data:`REASONS`, ``detail`` says what was seen."""

    def __init__(self, reason: str, detail: str) -> None:
        if reason not in REASONS:
            raise ValueError(f'unknown reason {reason!r}; known: {REASONS}')
        self.reason = reason
        self.detail = detail
        super().__init__(f'{reason}: {detail}')


def check_joints(names: Sequence[str], positions: Sequence[float],
                 joints: Sequence[str] = JOINT_NAMES) -> np.ndarray:
    """(4,) float64 positions [rad] in ``joints`` order from a JointState's ``name`` and ``position``.

    The names may come in any order and include other joints (each of ``joints`` exactly once); there must be
    one position per name, and the 4 used must be finite. Velocities are not looked at (optional).
    """
    names = [str(n) for n in names]
    missing = [j for j in joints if j not in names]
    doubled = sorted({j for j in joints if names.count(j) > 1})
    if missing or doubled:
        raise InputRefused('joints_names', f'names {names[:8]} lack {missing} / repeat {doubled}')
    try:
        values = np.asarray(positions, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputRefused('joints_count', f'positions are not numbers: {exc}') from None
    if values.size != len(names):
        raise InputRefused('joints_count', f'{values.size} positions for {len(names)} names')
    out = values if names == list(joints) else values[[names.index(j) for j in joints]]
    if not np.all(np.isfinite(out)):
        raise InputRefused('joints_non_finite', f'positions {out.tolist()}')
    return out.copy()


def check_image(image: Any, height: int, width: int, resize: bool = False) -> np.ndarray:
    """``image`` as an H x W x 3 uint8 array, of the policy's ``height`` x ``width`` [px] unless ``resize``."""
    a = np.asarray(image)
    if a.size == 0:
        raise InputRefused('image_empty', f'shape {a.shape}')
    if a.ndim != 3 or a.shape[2] != 3:
        raise InputRefused('image_channels', f'shape {a.shape}, expected H x W x 3')
    if a.dtype != np.uint8:
        raise InputRefused('image_dtype', f'{a.dtype}, expected uint8')
    if a.shape[:2] != (height, width) and not resize:
        raise InputRefused('image_size', f'{a.shape[0]}x{a.shape[1]}, expected {height}x{width} (not resizing)')
    return a


def decode_checked(msg: Any, height: int, width: int, resize: bool = False) -> np.ndarray:
    """RGB uint8 (H, W, 3) of a sensor_msgs Image (rgb8 / bgr8) or CompressedImage, checked by :func:`check_image`.

    Whatever the message holds, the outcome is the image or :class:`InputRefused`; never another exception.
    """
    try:
        compressed = hasattr(msg, 'format')
        n_bytes = len(msg.data)
        if compressed:
            if n_bytes == 0:
                raise InputRefused('image_empty', f'0 bytes of {msg.format!r}')
        else:
            h, w, enc = int(msg.height), int(msg.width), str(msg.encoding)
            if h == 0 or w == 0 or n_bytes == 0:
                raise InputRefused('image_empty', f'{h}x{w} {enc}, {n_bytes} bytes')
            if enc in OTHER_ENCODINGS:
                raise InputRefused('image_channels', f'encoding {enc!r} ({OTHER_ENCODINGS[enc]} channels), '
                                   'expected rgb8 or bgr8')
        image = decode_image(msg)
    except InputRefused:
        raise
    except Exception as exc:  # noqa: BLE001 - anything a malformed message makes the decoder raise
        raise InputRefused('image_undecodable', f'{type(exc).__name__}: {exc}') from None
    return check_image(image, height, width, resize)


class RefusalLog:
    """Which inputs are bad now (the reason their last message was refused) and how many were refused, by reason.

    Attributes:
        bad: input name -> reason, for the inputs whose last message was refused.
        counts: reason -> messages refused for it (every reason of :data:`REASONS`, from 0).
    """

    def __init__(self) -> None:
        self.bad: dict[str, str] = {}
        self.counts: dict[str, int] = dict.fromkeys(REASONS, 0)

    def refuse(self, name: str, reason: str) -> bool:
        """Count a refused message of input ``name``; True if the input was good until now."""
        if reason not in self.counts:
            raise ValueError(f'unknown reason {reason!r}; known: {REASONS}')
        self.counts[reason] += 1
        newly = name not in self.bad
        self.bad[name] = reason
        return newly

    def accept(self, name: str) -> bool:
        """A good message of input ``name``; True if the input was bad until now."""
        return self.bad.pop(name, None) is not None

    def counters(self) -> dict[str, int]:
        """``refused_<reason>`` -> count, for a status report."""
        return {f'refused_{r}': n for r, n in self.counts.items()}

    def flags(self) -> str:
        """The bad inputs as ``name:reason,...`` ('' when none)."""
        return ','.join(f'{n}:{r}' for n, r in self.bad.items())

    def describe(self) -> str:
        return 'refused: ' + ', '.join(f'{n} ({r})' for n, r in self.bad.items()) if self.bad else 'no input refused'
