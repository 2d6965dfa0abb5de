"""The one bag I/O module of ExACT: write episodes, read bags into time-aligned arrays, iterate messages.

Bags follow :mod:`exact.data.schema` (rosbag2 format 9, MCAP storage, one bag per episode). Messages are
rosbags message objects (pure Python, no ROS install needed); bytes serialised by rclpy can be written
with :meth:`BagWriter.write_raw` and rclpy can deserialise what is written here.

Arrays in ExACT are ordered by :data:`exact.constants.JOINT_NAMES`; images are RGB uint8 (H, W, 3).
Every failure to read names the bag file and, where it applies, the topic.

What a bag holds is taken from its storage files, never from the counts (or topic list) of ``metadata.yaml``.
Every reader of series (:func:`read_bag`, hence :func:`load_episode`, the training data and the workbench) puts
each topic through the one timeline check, :func:`clean_timeline`: a header stamp going backwards is a
:class:`BagError` naming the bag, the topic and the messages; a message repeating the stamp of the one before
it is dropped (the first kept) and counted (:class:`TimelineReport`, ``Series.timeline``,
``Episode.duplicates``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import shutil
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from exact.constants import JOINT_NAMES
from exact.data import schema
from exact.data.msgdefs import typestore

# ----------------------------------------------------------------------------------------------------------
# errors


class BagError(RuntimeError):
    """A bag cannot be read or written as asked; ``path`` and ``topic`` say where."""

    def __init__(self, path: str | Path, reason: str, topic: str | None = None):
        self.path = Path(path)
        self.topic = topic
        self.reason = reason
        where = f'{self.path}' + (f' [{topic}]' if topic else '')
        super().__init__(f'{where}: {reason}')


# ----------------------------------------------------------------------------------------------------------
# message builders and decoders (rosbags objects <-> numpy)


def _time(t: float):
    T = typestore().types['builtin_interfaces/msg/Time']
    sec = int(np.floor(t))
    nanosec = int(round((t - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return T(sec=sec, nanosec=nanosec)


def header(t: float, frame_id: str = ''):
    """std_msgs/Header with stamp ``t`` [s]."""
    H = typestore().types['std_msgs/msg/Header']
    return H(stamp=_time(t), frame_id=frame_id)


def stamp_seconds(msg: Any) -> float:
    """Header stamp of ``msg`` in seconds."""
    st = msg.header.stamp
    return st.sec + st.nanosec * 1e-9


def make_joint_state(t: float, positions: Sequence[float], velocities: Sequence[float] | None = None,
                     efforts: Sequence[float] | None = None, frame_id: str = schema.FRAME_BASE):
    """sensor_msgs/JointState named swing, boom, stick, bucket; positions [rad], velocities [rad/s]."""
    JS = typestore().types[schema.JOINT_STATE_TYPE]
    empty = np.zeros(0, dtype=np.float64)
    return JS(
        header=header(t, frame_id),
        name=list(JOINT_NAMES),
        position=np.asarray(positions, dtype=np.float64).reshape(4),
        velocity=empty if velocities is None else np.asarray(velocities, dtype=np.float64).reshape(4),
        effort=empty if efforts is None else np.asarray(efforts, dtype=np.float64).reshape(-1),
    )


def make_valve_command(t: float, values: Sequence[float], frame_id: str = schema.FRAME_BASE):
    """exact_msgs/ValveCommand; ``values`` [counts] in joint order, range-checked to uint16."""
    v = np.asarray(values, dtype=np.float64).reshape(4)
    if not np.all(np.isfinite(v)) or np.any(v < 0) or np.any(v > 65535):
        raise ValueError(f'valve command {v.tolist()} is not representable as uint16 counts')
    VC = typestore().types[schema.VALVE_COMMAND_TYPE]
    r = np.rint(v).astype(int)
    return VC(header=header(t, frame_id), swing=int(r[0]), boom=int(r[1]), stick=int(r[2]), bucket=int(r[3]))


def make_temperature(t: float, celsius: float, variance: float = 0.0, frame_id: str = schema.FRAME_BASE):
    """sensor_msgs/Temperature with header stamp ``t`` [s]: ``celsius`` [degC], ``variance`` [degC^2] (0 = unknown)."""
    T = typestore().types[schema.TEMPERATURE_TYPE]
    return T(header=header(t, frame_id), temperature=float(celsius), variance=float(variance))


def make_float64(value: float):
    """std_msgs/Float64 (no header: write it with ``log_time_ns``), e.g. the payload of ``schema.PAYLOAD``."""
    return typestore().types[schema.FLOAT64_TYPE](data=float(value))


def make_compressed_image(t: float, rgb: np.ndarray, fmt: str = 'jpeg', quality: int = 90,
                          frame_id: str = schema.FRAME_CAMERA):
    """sensor_msgs/CompressedImage from an RGB uint8 (H, W, 3) array."""
    rgb = _check_rgb(rgb)
    ext = {'jpeg': '.jpg', 'png': '.png'}[fmt]
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if fmt == 'jpeg' else []
    ok, buf = cv2.imencode(ext, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise ValueError(f'cannot encode image as {fmt}')
    CI = typestore().types[schema.COMPRESSED_IMAGE_TYPE]
    return CI(header=header(t, frame_id), format=fmt, data=buf.reshape(-1).astype(np.uint8))


def make_image(t: float, rgb: np.ndarray, frame_id: str = schema.FRAME_MAP):
    """sensor_msgs/Image (rgb8) from an RGB uint8 (H, W, 3) array."""
    rgb = _check_rgb(rgb)
    h, w, _ = rgb.shape
    IM = typestore().types[schema.IMAGE_TYPE]
    return IM(header=header(t, frame_id), height=h, width=w, encoding='rgb8', is_bigendian=0, step=w * 3,
              data=np.ascontiguousarray(rgb).reshape(-1))


def make_point_cloud(t: float, points: np.ndarray, frame_id: str = schema.FRAME_LIDAR):
    """sensor_msgs/PointCloud2 with float32 fields x, y, z [m] from an (N, 3) array."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float32).reshape(-1, 3))
    ts = typestore().types
    PF = ts['sensor_msgs/msg/PointField']
    fields = [PF(name=n, offset=4 * i, datatype=PF.FLOAT32, count=1) for i, n in enumerate('xyz')]
    PC = ts[schema.POINT_CLOUD_TYPE]
    return PC(header=header(t, frame_id), height=1, width=len(pts), fields=fields, is_bigendian=False,
              point_step=12, row_step=12 * len(pts), data=pts.view(np.uint8).reshape(-1), is_dense=True)


def _check_rgb(rgb: np.ndarray) -> np.ndarray:
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f'expected an RGB uint8 (H, W, 3) image, got {rgb.dtype} {rgb.shape}')
    return rgb


def joint_state_arrays(msg: Any, where: str = '') -> tuple[np.ndarray, np.ndarray]:
    """(positions (4,), velocities (4,) or NaN) of a JointState, reordered by name to JOINT_NAMES."""
    names = list(msg.name)
    pos = np.asarray(msg.position, dtype=np.float64)
    vel = np.asarray(msg.velocity, dtype=np.float64)
    if names != list(JOINT_NAMES):
        missing = [n for n in JOINT_NAMES if n not in names]
        if missing or len(names) != len(pos):
            raise ValueError(f'{where}joint names {names} do not contain {list(JOINT_NAMES)} (missing {missing})')
        order = [names.index(n) for n in JOINT_NAMES]
        pos = pos[order]
        vel = vel[order] if len(vel) == len(names) else vel
    if len(pos) != 4:
        raise ValueError(f'{where}expected 4 positions, got {len(pos)}')
    if len(vel) != 4:
        vel = np.full(4, np.nan)
    return pos, vel


def valve_array(msg: Any) -> np.ndarray:
    """(4,) float64 [counts] of a ValveCommand."""
    return np.array([msg.swing, msg.boom, msg.stick, msg.bucket], dtype=np.float64)


def decode_image(msg: Any) -> np.ndarray:
    """RGB uint8 (H, W, 3) from a sensor_msgs Image (rgb8/bgr8/mono8) or CompressedImage."""
    if hasattr(msg, 'format'):
        buf = np.asarray(msg.data, dtype=np.uint8)
        bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f'cannot decode compressed image (format {msg.format!r}, {len(buf)} bytes)')
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    h, w, enc = int(msg.height), int(msg.width), msg.encoding
    data = np.asarray(msg.data, dtype=np.uint8)
    if enc in ('rgb8', 'bgr8'):
        if data.size < h * int(msg.step) or int(msg.step) < 3 * w:
            raise ValueError(f'image data of {data.size} bytes too short for {h}x{w} {enc} step {msg.step}')
        img = data[: h * int(msg.step)].reshape(h, int(msg.step))[:, : 3 * w].reshape(h, w, 3)
        return img[..., ::-1].copy() if enc == 'bgr8' else img.copy()
    if enc == 'mono8':
        img = data[: h * int(msg.step)].reshape(h, int(msg.step))[:, :w]
        return np.repeat(img[..., None], 3, axis=2)
    raise ValueError(f'unsupported image encoding {enc!r}')


def decode_point_cloud(msg: Any) -> np.ndarray:
    """(N, 3) float32 x, y, z [m] of a PointCloud2 (fields x, y, z as FLOAT32, any point_step)."""
    offsets = {f.name: (f.offset, f.datatype) for f in msg.fields}
    for n in 'xyz':
        if n not in offsets:
            raise ValueError(f'point cloud has no field {n!r} (fields: {sorted(offsets)})')
        if offsets[n][1] != 7:  # PointField.FLOAT32
            raise ValueError(f'point cloud field {n!r} is not FLOAT32 (datatype {offsets[n][1]})')
    n_pts = int(msg.width) * int(msg.height)
    step = int(msg.point_step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if data.size < n_pts * step:
        raise ValueError(f'point cloud data of {data.size} bytes too short for {n_pts} points of {step} bytes')
    rows = data[: n_pts * step].reshape(n_pts, step)
    out = np.empty((n_pts, 3), dtype=np.float32)
    for i, n in enumerate('xyz'):
        off = offsets[n][0]
        out[:, i] = rows[:, off: off + 4].copy().view('<f4' if not msg.is_bigendian else '>f4').reshape(-1)
    return out


# ----------------------------------------------------------------------------------------------------------
# writing


class BagWriter:
    """Write one episode bag (rosbag2 format 9, MCAP).

    >>> with BagWriter('episode_000') as bag:
    ...     bag.write(schema.JOINT_STATES, make_joint_state(0.0, [0, 0.1, 1.2, 0.3]))

    Topics are registered on first use with the schema's type (or ``msgtype``). The log time defaults to the
    message's header stamp.
    """

    def __init__(self, path: str | Path, overwrite: bool = False):
        self.path = Path(path)
        if self.path.exists():
            if not overwrite:
                raise BagError(self.path, 'exists already (pass overwrite=True to replace it)')
            shutil.rmtree(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}

    def _connection(self, topic: str, msgtype: str | None):
        conn = self._connections.get(topic)
        if conn is None:
            msgtype = msgtype or schema.TOPICS.get(topic)
            if msgtype is None:
                raise BagError(self.path, 'topic is not in the schema: give msgtype', topic)
            conn = self._writer.add_connection(topic, msgtype, typestore=typestore())
            self._connections[topic] = conn
            self.counts[topic] = 0
        elif msgtype is not None and conn.msgtype != msgtype:
            raise BagError(self.path, f'topic holds {conn.msgtype}, cannot write {msgtype}', topic)
        return conn

    def write(self, topic: str, msg: Any, log_time_ns: int | None = None, msgtype: str | None = None) -> None:
        """Serialise and write a rosbags message object."""
        conn = self._connection(topic, msgtype)
        if log_time_ns is None:
            log_time_ns = int(round(stamp_seconds(msg) * 1e9))
        data = typestore().serialize_cdr(msg, conn.msgtype)
        self._writer.write(conn, int(log_time_ns), data)
        self.counts[topic] += 1

    def write_raw(self, topic: str, msgtype: str, data: bytes | memoryview, log_time_ns: int) -> None:
        """Write already CDR-serialised bytes (e.g. from ``rclpy.serialization.serialize_message``)."""
        conn = self._connection(topic, msgtype)
        self._writer.write(conn, int(log_time_ns), data)
        self.counts[topic] += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ----------------------------------------------------------------------------------------------------------
# reading


def deserialize(raw: bytes | memoryview, msgtype: str) -> Any:
    """Deserialise CDR bytes into a rosbags message object.

    rclpy (Fast CDR) aligns an empty trailing sequence of 8-byte elements (e.g. a JointState without
    efforts) and so writes up to 7 bytes more than rosbags' strict size check accepts. Those trailing
    alignment bytes are tolerated here; any other size mismatch is an error.
    """
    store = typestore()
    try:
        return store.deserialize_cdr(raw, msgtype)
    except Exception as first:
        if 'size mismatch' not in str(first):
            raise
        raw = bytes(raw)
        for cut in range(1, 8):
            try:
                return store.deserialize_cdr(raw[:-cut], msgtype)
            except Exception:
                continue
        raise


@dataclasses.dataclass
class BagMessage:
    """One message of a bag: topic, type, log time [ns], header stamp [s] (log time if no header), message.

    ``raw`` is the serialised (CDR) message as stored: equal bytes, identical messages (header included).
    rosbags decodes byte arrays (image data) as views into it, so keeping it costs little memory.
    """

    topic: str
    msgtype: str
    log_time_ns: int
    stamp: float
    msg: Any
    raw: bytes | memoryview = b''


def bag_paths(paths: str | Path | Iterable[str | Path]) -> list[Path]:
    """Expand bags and directories of bags (a bag is a directory with metadata.yaml) into sorted bag paths."""
    if isinstance(paths, (str, Path)):
        paths = [paths]
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        if not p.exists():
            raise BagError(p, 'no such bag or directory')
        if (p / 'metadata.yaml').is_file():
            out.append(p)
        elif p.is_dir():
            found = sorted(c for c in p.iterdir() if (c / 'metadata.yaml').is_file())
            if not found:
                raise BagError(p, 'is neither a bag (no metadata.yaml) nor a directory of bags')
            out.extend(found)
        else:
            raise BagError(p, 'is not a bag directory (expected a folder with metadata.yaml and an .mcap file)')
    return out


def bag_digest(path: str | Path) -> str:
    """The identity of a recording: SHA-256 (hex, first 16 digits) of the bag's storage files (suffix and bytes, in
    name order; not ``metadata.yaml``). Two bags of one name but other content differ here; a copy or a rename does
    not. BagError where there is no storage file."""
    path = Path(path)
    if not (path / 'metadata.yaml').is_file():
        raise BagError(path, 'is not a bag to fingerprint (no metadata.yaml)')
    files = sorted(f for f in path.iterdir() if f.is_file() and f.name != 'metadata.yaml')
    if not files:
        raise BagError(path, 'no storage file to fingerprint (expected a bag folder with an .mcap file)')
    h = hashlib.sha256()
    for f in files:
        h.update(f.suffix.encode() + b'\0')
        with f.open('rb') as fh:
            for block in iter(lambda: fh.read(1 << 20), b''):
                h.update(block)
    return h.hexdigest()[:16]


def open_reader(path: Path) -> Reader:
    """An opened rosbags ``Reader`` of the bag folder ``path`` (the caller closes it); BagError saying what is wrong.

    The one place a bag is opened for reading (``exact.io.rawbag`` streams raw messages through it too).
    """
    if not path.exists():
        raise BagError(path, 'no such bag')
    if not (path / 'metadata.yaml').is_file():
        raise BagError(path, 'not a finished rosbag2 bag: metadata.yaml is missing (an unfinished recording? '
                             'see python -m exact.io.recording)')
    reader = Reader(path)
    try:
        reader.open()
    except Exception as exc:  # rosbags raises several types for damaged files
        raise BagError(path, f'cannot open (corrupt or truncated?): {exc}') from exc
    return reader


def _file_connections(reader: Reader) -> list[Any]:
    """The connections as the bag's storage files record them (not ``metadata.yaml``'s topic list and counts).

    rosbags takes a bag's topics and counts from ``metadata.yaml`` and yields only the messages of topics listed
    there; a metadata file that was edited or written by another tool can claim 0 messages of a topic the files
    hold (or leave the topic out). The storage files' own channels (counts from the MCAP summary, or a scan of a
    file without one) are what is really there; passing them to ``Reader.messages`` reads every message.
    """
    storages = getattr(reader.storage, 'storages', None)
    if not storages:  # not a bag directory of the layout rosbags 0.11 uses: fall back to what the reader says
        return list(reader.connections)
    out: list[Any] = []
    for storage in storages:
        for c in storage.connections:
            same = next((i for i, o in enumerate(out) if (o.topic, o.msgtype, o.ext, o.digest) ==
                         (c.topic, c.msgtype, c.ext, c.digest)), None)
            if same is None:
                out.append(c)
            else:  # the same channel in the next file of a split bag
                out[same] = out[same]._replace(msgcount=out[same].msgcount + c.msgcount)
    return out


def bag_topics(path: str | Path) -> dict[str, tuple[str, int]]:
    """topic -> (message type, message count) as the bag's storage files record them.

    The counts come from the files (their index), not from ``metadata.yaml``; they are for overviews and
    progress bars: loaders decide from the messages they read.
    """
    path = Path(path)
    reader = open_reader(path)
    try:
        out: dict[str, tuple[str, int]] = {}
        for c in _file_connections(reader):
            msgtype, count = out.get(c.topic, (c.msgtype, 0))
            out[c.topic] = (msgtype, count + c.msgcount)
        return out
    except Exception as exc:
        raise BagError(path, f'cannot read the topics (corrupt or truncated?): {type(exc).__name__}: {exc}') from exc
    finally:
        reader.close()


def stored_messages(path: str | Path, topics: Iterable[str] | None = None,
                    require: Iterable[str] = ()) -> Iterator[tuple[Any, int, bytes]]:
    """(connection, log time [ns], CDR bytes) of the stored messages of ``topics`` (None: all), in log-time order.

    The one read loop of the bags (deserialised by :func:`iter_messages`, raw by ``exact.io.rawbag.iter_raw``):
    every message the storage files hold, whatever ``metadata.yaml`` claims (see ``bag_topics``); ``require``
    topics must be present. A read failure is a BagError naming the bag and the topic being read. Use it in a
    ``with contextlib.closing(...)`` (or exhaust it) so the bag is closed when the caller stops early.
    """
    path = Path(path)
    reader = open_reader(path)
    try:
        try:
            file_conns = _file_connections(reader)
        except Exception as exc:
            raise BagError(path, f'cannot read the topics (corrupt or truncated?): {type(exc).__name__}: '
                                 f'{exc}') from exc
        present = {c.topic for c in file_conns}
        for t in require:
            if t not in present:
                raise BagError(path, f'topic missing (bag has: {sorted(present)})', t)
        wanted = None if topics is None else set(topics)
        conns = [c for c in file_conns if wanted is None or c.topic in wanted]
        if not conns:
            return
        current = None
        try:
            for conn, log_time, raw in reader.messages(connections=conns):
                current = conn.topic
                yield conn, log_time, raw
        except Exception as exc:
            raise BagError(path, f'cannot read (corrupt or truncated?): {type(exc).__name__}: {exc}', current) from exc
    finally:
        reader.close()


def iter_messages(path: str | Path, topics: Iterable[str] | None = None,
                  require: Iterable[str] = ()) -> Iterator[BagMessage]:
    """Iterate the messages of one bag in log-time order, deserialised; ``require`` topics must be present.

    Every message the storage files hold is read, whatever ``metadata.yaml`` claims (see ``bag_topics``).
    """
    path = Path(path)
    with contextlib.closing(stored_messages(path, topics, require)) as stored:
        for conn, log_time, raw in stored:
            try:
                msg = deserialize(raw, conn.msgtype)
            except Exception as exc:
                raise BagError(path, f'corrupt message at log time {log_time} ns: {exc}', conn.topic) from exc
            stamp = stamp_seconds(msg) if hasattr(msg, 'header') else log_time * 1e-9
            yield BagMessage(conn.topic, conn.msgtype, log_time, stamp, msg, raw)


@dataclasses.dataclass
class Series:
    """Messages of one topic: header stamps [s], log times [ns] and decoded values.

    ``values`` is an (N, ...) array for joints/valves, else a list (images: lazily decoded frames).
    ``timeline``: what :func:`clean_timeline` found (None: read without the check, ``read_bag(clean=False)``).
    """

    topic: str
    msgtype: str
    stamps: np.ndarray
    log_times_ns: np.ndarray
    values: Any
    velocities: np.ndarray | None = None
    timeline: TimelineReport | None = None

    def __len__(self) -> int:
        return len(self.stamps)


class LazyImages(Sequence):
    """Image frames of a topic, decoded (RGB uint8) on access and not kept."""

    def __init__(self, msgs: list[Any], where: str):
        self._msgs = msgs
        self._where = where

    def __len__(self) -> int:
        return len(self._msgs)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        try:
            return decode_image(self._msgs[i])
        except ValueError as exc:
            raise ValueError(f'{self._where} frame {i}: {exc}') from exc

    @property
    def shape(self) -> tuple[int, int, int]:
        """(H, W, 3) of the first frame."""
        return self[0].shape


def _decode_series(path: Path, topic: str, msgtype: str, msgs: list[BagMessage]) -> Series:
    stamps = np.array([m.stamp for m in msgs], dtype=np.float64)
    logs = np.array([m.log_time_ns for m in msgs], dtype=np.int64)
    where = f'{path} [{topic}] '
    if msgtype == schema.JOINT_STATE_TYPE:
        pos = np.empty((len(msgs), 4))
        vel = np.empty((len(msgs), 4))
        for i, m in enumerate(msgs):
            try:
                pos[i], vel[i] = joint_state_arrays(m.msg)
            except ValueError as exc:
                raise BagError(path, f'message {i}: {exc}', topic) from exc
        return Series(topic, msgtype, stamps, logs, pos, vel)
    if msgtype == schema.VALVE_COMMAND_TYPE:
        vals = np.array([valve_array(m.msg) for m in msgs], dtype=np.float64).reshape(-1, 4)
        return Series(topic, msgtype, stamps, logs, vals)
    if msgtype in (schema.IMAGE_TYPE, schema.COMPRESSED_IMAGE_TYPE):
        return Series(topic, msgtype, stamps, logs, LazyImages([m.msg for m in msgs], where))
    if msgtype == schema.POINT_CLOUD_TYPE:
        clouds = []
        for i, m in enumerate(msgs):
            try:
                clouds.append(decode_point_cloud(m.msg))
            except ValueError as exc:
                raise BagError(path, f'message {i}: {exc}', topic) from exc
        return Series(topic, msgtype, stamps, logs, clouds)
    return Series(topic, msgtype, stamps, logs, [m.msg for m in msgs])


def read_bag(path: str | Path, topics: Iterable[str] | None = None,
             require: Iterable[str] = (), clean: bool = True) -> dict[str, Series]:
    """Read one bag into per-topic :class:`Series` (all topics unless ``topics`` is given).

    ``clean`` (the default) puts every topic through :func:`clean_timeline`: stamps going backwards raise
    :class:`BagError`, repeated stamps are dropped and counted in ``Series.timeline``. ``clean=False`` returns
    the messages exactly as stored (tools that inspect or copy a bag).
    """
    path = Path(path)
    require = list(require)
    wanted = None if topics is None else set(topics) | set(require)
    by_topic: dict[str, list[BagMessage]] = {}
    types: dict[str, str] = {}
    for m in iter_messages(path, wanted, require=require):
        by_topic.setdefault(m.topic, []).append(m)
        types[m.topic] = m.msgtype
    for t in require:
        if not by_topic.get(t):
            raise BagError(path, 'topic has no messages', t)
    out = {}
    for t, msgs in by_topic.items():
        report = None
        if clean:
            stamps = np.array([m.stamp for m in msgs], dtype=np.float64)
            keep, report = clean_timeline(path, t, stamps, [m.raw for m in msgs])
            if report.duplicates:
                msgs = [msgs[i] for i in keep]
        series = _decode_series(path, t, types[t], msgs)
        series.timeline = report
        out[t] = series
    return out


# ----------------------------------------------------------------------------------------------------------
# the timeline check (one rule for every reader of series)


@dataclasses.dataclass(frozen=True)
class TimelineReport:
    """What :func:`clean_timeline` did to one topic of one bag.

    Attributes:
        topic: The topic.
        messages: Messages read.
        duplicates: Messages dropped for repeating the header stamp of the message before (the first is kept).
        differing: Of those, how many differ in content from the message kept (same stamp, other values).
    """

    topic: str
    messages: int
    duplicates: int = 0
    differing: int = 0

    @property
    def kept(self) -> int:
        """Messages left."""
        return self.messages - self.duplicates

    def warning(self, bag: str) -> str | None:
        """One line for logs (``bag``: how to name the bag, e.g. its directory name), or None if nothing dropped."""
        if not self.duplicates:
            return None
        extra = f', {self.differing} of them with different values' if self.differing else ''
        return (f'{bag} [{self.topic}]: dropped {self.duplicates} of {self.messages} messages '
                f'({100 * self.duplicates / self.messages:.1f}%) with a duplicated header stamp{extra} '
                f'(kept the first)')


def clean_timeline(path: str | Path, topic: str, stamps: np.ndarray,
                   content: np.ndarray | Sequence[Any] | None = None) -> tuple[np.ndarray, TimelineReport]:
    """The one timeline check of a topic's messages, in the order they were read (log time).

    Args:
        path: The bag (named in errors).
        topic: The topic (named in errors and in the report).
        stamps: (N,) header stamps [s].
        content: Per message what "the same message" means for the report: an (N, ...) array compared row by
            row, or a sequence of comparable items (``BagMessage.raw``); None counts no differences.

    Returns:
        (indices of the messages to keep (ascending), report).

    Raises:
        BagError: A stamp is not finite, or a stamp is earlier than the one before it (the text names the bag, the
            topic, how many go backwards and the first such message with both stamps): such a recording cannot be
            put on one time line and is never reordered or used silently.

    A message with the same stamp as the message before it is a duplicate: dropped, the first kept, and counted
    (``report.duplicates``; ``report.differing`` of them had other content than the message kept).
    """
    path = Path(path)
    stamps = np.asarray(stamps, dtype=np.float64).reshape(-1)
    n = len(stamps)
    if not np.all(np.isfinite(stamps)):
        raise BagError(path, f'{int((~np.isfinite(stamps)).sum())} non-finite header stamps', topic)
    d = np.diff(stamps)
    back = np.flatnonzero(d < 0)
    if len(back):
        i = int(back[0]) + 1
        raise BagError(path, f'header stamps are not monotonic: {len(back)} go backwards (first: message '
                             f'{i} at t={stamps[i]:.6f} s after t={stamps[i - 1]:.6f} s); the recording '
                             f'cannot be put on one time line (fix its clock or split the bag)', topic)
    dup = np.flatnonzero(d == 0) + 1
    differing = 0
    if len(dup) and content is not None:
        if isinstance(content, np.ndarray):
            a = content.reshape(n, -1)
            differing = int(np.sum(np.any(a[dup] != a[dup - 1], axis=1)))
        else:
            differing = sum(1 for i in dup if content[i] != content[i - 1])
    keep = np.ones(n, bool)
    keep[dup] = False
    return np.flatnonzero(keep), TimelineReport(topic, n, int(len(dup)), int(differing))


# ----------------------------------------------------------------------------------------------------------
# time alignment


def align_indices(ref: np.ndarray, stamps: np.ndarray, tolerance: float) -> np.ndarray:
    """For each reference stamp, the index of the nearest ``stamps`` entry within ``tolerance`` [s], else -1."""
    ref = np.asarray(ref, dtype=np.float64)
    stamps = np.asarray(stamps, dtype=np.float64)
    if len(stamps) == 0:
        return np.full(len(ref), -1, dtype=np.int64)
    order = np.argsort(stamps, kind='stable')
    s = stamps[order]
    hi = np.clip(np.searchsorted(s, ref), 0, len(s) - 1)
    lo = np.clip(hi - 1, 0, len(s) - 1)
    pick = np.where(np.abs(s[lo] - ref) <= np.abs(s[hi] - ref), lo, hi)
    idx = order[pick]
    idx[np.abs(stamps[idx] - ref) > tolerance] = -1
    return idx


@dataclasses.dataclass
class Episode:
    """One episode as time-aligned arrays on the joint-state timeline.

    Attributes:
        path: the bag.
        t: (N,) header stamps of the joint states [s].
        joints: (N, 4) measured joint positions [rad].
        joint_velocities: (N, 4) measured velocities [rad/s] (NaN where the bag has none).
        valve: (N, 4) valve commands [counts] aligned to ``t`` (NaN where none within tolerance), or None.
        joint_target: (N, 4) joint-position targets [rad] or None.
        rc_valve: (N, 4) remote-control commands [counts] or None.
        images: stream name ('camera', 'dig', 'dump') -> frames aligned to ``t`` (lazy, RGB uint8).
        unmatched: topic -> number of reference steps without a sample within tolerance.
        timeline: topic -> what the timeline check found, for every topic read (see :func:`clean_timeline`).
    """

    path: Path
    t: np.ndarray
    joints: np.ndarray
    joint_velocities: np.ndarray
    valve: np.ndarray | None = None
    joint_target: np.ndarray | None = None
    rc_valve: np.ndarray | None = None
    images: dict[str, Sequence[np.ndarray]] = dataclasses.field(default_factory=dict)
    unmatched: dict[str, int] = dataclasses.field(default_factory=dict)
    timeline: dict[str, TimelineReport] = dataclasses.field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def duplicates(self) -> dict[str, int]:
        """topic -> messages dropped for a duplicated header stamp (only topics where any were)."""
        return {t: r.duplicates for t, r in self.timeline.items() if r.duplicates}

    @property
    def messages(self) -> dict[str, int]:
        """topic -> messages read and kept (after the timeline check), for every topic read."""
        return {t: r.kept for t, r in self.timeline.items()}

    @property
    def warnings(self) -> list[str]:
        """One line per topic that had duplicates dropped (``TimelineReport.warning``, naming the bag)."""
        return [w for r in self.timeline.values() if (w := r.warning(self.path.name))]


class _AlignedFrames(Sequence):
    def __init__(self, frames: Sequence[np.ndarray], idx: np.ndarray):
        self._frames = frames
        self._idx = idx

    def __len__(self) -> int:
        return len(self._idx)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        j = int(self._idx[i])
        if j < 0:
            raise IndexError(f'step {i} has no image within tolerance')
        return self._frames[j]


def load_episode(path: str | Path, topics: Iterable[str] | None = None, tolerance: float = 0.05,
                 require: Iterable[str] = (schema.JOINT_STATES,)) -> Episode:
    """Read a bag and align every topic to the joint-state timeline (nearest stamp within ``tolerance`` [s]).

    Every topic read goes through :func:`clean_timeline` first: stamps going backwards are a :class:`BagError`,
    duplicated stamps are dropped and counted (``Episode.duplicates``, ``Episode.warnings``).
    """
    path = Path(path)
    require = list(require)
    if schema.JOINT_STATES not in require:
        require.append(schema.JOINT_STATES)
    series = read_bag(path, topics, require=require)
    js = series[schema.JOINT_STATES]
    t = js.stamps
    ep = Episode(path=path, t=t, joints=js.values, joint_velocities=js.velocities,
                 timeline={name: s.timeline for name, s in series.items() if s.timeline is not None})

    def aligned(topic: str) -> np.ndarray | None:
        s = series.get(topic)
        if s is None:
            return None
        idx = align_indices(t, s.stamps, tolerance)
        out = np.full((len(t), 4), np.nan)
        ok = idx >= 0
        out[ok] = s.values[idx[ok]]
        ep.unmatched[topic] = int((~ok).sum())
        return out

    ep.valve = aligned(schema.VALVE_CMD)
    ep.rc_valve = aligned(schema.RC_VALVE_CMD)
    ep.joint_target = aligned(schema.JOINT_TARGET)
    for name, topic in schema.IMAGE_TOPICS.items():
        s = series.get(topic)
        if s is not None:
            idx = align_indices(t, s.stamps, tolerance)
            ep.unmatched[topic] = int((idx < 0).sum())
            ep.images[name] = _AlignedFrames(s.values, idx)
    return ep


def load_episodes(paths: str | Path | Iterable[str | Path], **kwargs) -> list[Episode]:
    """:func:`load_episode` for every bag in ``paths`` (bags and directories of bags)."""
    return [load_episode(p, **kwargs) for p in bag_paths(paths)]
