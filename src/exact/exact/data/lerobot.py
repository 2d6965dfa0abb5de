"""LeRobot datasets <-> schema bags: ``exact dataset export --format lerobot`` and ``exact dataset import``.

The export writes the LeRobotDataset v3.0 layout (LeRobot's ``lerobot.datasets.utils``: ``INFO_PATH``,
``DEFAULT_DATA_PATH``, ``DEFAULT_EPISODES_PATH``, ``DEFAULT_TASKS_PATH``), all episodes in one file each::

    meta/info.json                          codebase_version v3.0, fps, features, path templates, totals
    meta/stats.json                         mean, std, min, max, count of the numeric features
    meta/tasks.parquet                      task (the index, as pandas writes it) -> task_index
    meta/episodes/chunk-000/file-000.parquet  episode_index, tasks, length, dataset_from/to_index, file indices
    data/chunk-000/file-000.parquet         one row per step

Features (per step on the joint-state timeline of the bag, ``bagio.load_episode``): ``observation.state`` joint
positions [rad] and ``observation.velocity`` [rad/s] (names swing, boom, stick, bucket), ``action`` (the valve
command [counts] from /excavator/valve_cmd, else the remote control's, else the joint target [rad]; the topic is in
the feature's ``info``), ``observation.images.front`` / ``.dig`` / ``.dump`` as dtype ``image`` (PNG bytes in the
parquet, LeRobot's non-video image feature: lossless, no video codec needed), and LeRobot's ``timestamp``,
``frame_index``, ``episode_index``, ``index``, ``task_index``. Videos (dtype ``video``, mp4) are not written: no
decoder LeRobot uses (torchcodec, PyAV) is installed here to check them.

The import reads that layout (v3.0, and v2.x whose data files are ``data/chunk-*/episode_*.parquet``) back into
one bag per episode: joint states, the action on its topic, images (the camera as PNG CompressedImage).
"""

from __future__ import annotations

import io
import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from exact.constants import JOINT_NAMES
from exact.data import bagio, schema

CODEBASE_VERSION = 'v3.0'
FPS = 10
DATA_PATH = 'data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet'
EPISODES_PATH = 'meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet'
TASKS_PATH = 'meta/tasks.parquet'
ROBOT_TYPE = 'exact_excavator_21t'
#: image stream of a bag -> LeRobot image key
IMAGE_KEYS = {'camera': 'observation.images.front', 'dig': 'observation.images.dig', 'dump': 'observation.images.dump'}
#: action topics, in the order the export looks for them (bag attribute, topic, unit)
ACTION_SOURCES = (('valve', schema.VALVE_CMD, 'counts'), ('rc_valve', schema.RC_VALVE_CMD, 'counts'),
                  ('joint_target', schema.JOINT_TARGET, 'rad'))


class DatasetError(ValueError):
    """A LeRobot dataset or a bag that cannot be converted; the message names the file and the feature."""


def _pa():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - pinned in requirements.txt
        raise DatasetError('LeRobot datasets need pyarrow (requirements.txt)') from exc
    return pa, pq


def _vector(names: Sequence[str], info: dict | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {'dtype': 'float32', 'shape': [len(names)], 'names': list(names)}
    if info:
        out['info'] = info
    return out


def _episode_rows(ep: bagio.Episode, action: np.ndarray, episode: int, start: int) -> dict[str, Any]:
    n = len(ep)
    cols: dict[str, Any] = {
        'observation.state': ep.joints.astype(np.float32),
        'observation.velocity': ep.joint_velocities.astype(np.float32),
        'action': action.astype(np.float32), 'timestamp': (ep.t - ep.t[0]).astype(np.float32),
        'frame_index': np.arange(n, dtype=np.int64), 'episode_index': np.full(n, episode, np.int64),
        'index': np.arange(start, start + n, dtype=np.int64), 'task_index': np.zeros(n, np.int64)}
    for stream, key in IMAGE_KEYS.items():
        if stream in ep.images:
            cols[key] = [_png(ep.images[stream][i], f'{ep.path}: {stream} step {i}') for i in range(n)]
    return cols


def _png(rgb: np.ndarray, where: str) -> bytes:
    ok, buf = cv2.imencode('.png', cv2.cvtColor(np.asarray(rgb), cv2.COLOR_RGB2BGR))
    if not ok:
        raise DatasetError(f'{where}: cannot encode the image as PNG')
    return buf.tobytes()


def _action(ep: bagio.Episode) -> tuple[np.ndarray, str, str]:
    for attr, topic, unit in ACTION_SOURCES:
        values = getattr(ep, attr)
        if values is not None and not np.isnan(values).all():
            return values, topic, unit
    raise DatasetError(f'{ep.path}: no action topic ({", ".join(t for _, t, _ in ACTION_SOURCES)})')


def export_lerobot(bags: str | Path | Iterable[str | Path], out: str | Path, task: str, *,
                   fps: int = FPS, progress: bool = False) -> dict[str, Any]:
    """Write the bags as one LeRobotDataset v3.0 in ``out`` (must not exist); returns its ``info.json``."""
    from tqdm import tqdm

    pa, _ = _pa()
    out = Path(out)
    if out.exists():
        raise DatasetError(f'{out}: exists already (choose a new --out)')
    paths = bagio.bag_paths(bags)
    if not paths:
        raise DatasetError(f'{bags}: no bags')
    columns: dict[str, list] = {}
    episodes: list[dict[str, Any]] = []
    features: dict[str, Any] | None = None
    for e, path in enumerate(tqdm(paths, desc='export', unit='bag', disable=not progress)):
        ep = bagio.load_episode(path, require=(schema.JOINT_STATES,))
        action, topic, unit = _action(ep)
        rows = _episode_rows(ep, action, e, sum(x['length'] for x in episodes))
        feats = _features(ep, rows, topic, unit)
        if features is not None and feats != features:
            raise DatasetError(f'{path}: its topics or image sizes differ from the first bag\'s ({paths[0].name})')
        features = feats
        for k, v in rows.items():
            columns.setdefault(k, []).append(v)
        start = int(rows['index'][0])
        episodes.append({'episode_index': e, 'tasks': [task], 'length': len(ep), 'dataset_from_index': start,
                         'dataset_to_index': start + len(ep), 'data/chunk_index': 0, 'data/file_index': 0,
                         'meta/episodes/chunk_index': 0, 'meta/episodes/file_index': 0, 'exact/bag': path.name,
                         'exact/start_time': float(ep.t[0])})
    data = {k: (np.concatenate(v) if isinstance(v[0], np.ndarray) else sum(v, [])) for k, v in columns.items()}
    _write_parquet(out / DATA_PATH.format(chunk_index=0, file_index=0), _data_table(data, features))
    _write_parquet(out / EPISODES_PATH.format(chunk_index=0, file_index=0), pa.Table.from_pylist(episodes))
    _write_tasks(out / TASKS_PATH, [task])
    info = {'codebase_version': CODEBASE_VERSION, 'robot_type': ROBOT_TYPE, 'total_episodes': len(episodes),
            'total_frames': len(data['index']), 'total_tasks': 1, 'chunks_size': 1000, 'data_files_size_in_mb': 100,
            'video_files_size_in_mb': 200, 'fps': int(fps), 'splits': {'train': f'0:{len(episodes)}'},
            'data_path': DATA_PATH, 'video_path': None, 'features': features}
    (out / 'meta' / 'info.json').write_text(json.dumps(info, indent=4) + '\n')
    stats = {k: _stats(data[k]) for k in ('observation.state', 'observation.velocity', 'action')
             if not np.isnan(data[k]).all()}  # bags without velocities: no statistics of them
    (out / 'meta' / 'stats.json').write_text(json.dumps(stats, indent=4) + '\n')
    return info


def _features(ep: bagio.Episode, rows: dict[str, Any], topic: str, unit: str) -> dict[str, Any]:
    feats: dict[str, Any] = {
        'observation.state': _vector(JOINT_NAMES, {'unit': 'rad', 'topic': schema.JOINT_STATES}),
        'observation.velocity': _vector(JOINT_NAMES, {'unit': 'rad/s', 'topic': schema.JOINT_STATES}),
        'action': _vector(JOINT_NAMES, {'unit': unit, 'topic': topic})}
    for stream, key in IMAGE_KEYS.items():
        if key in rows:
            h, w = np.asarray(ep.images[stream][0]).shape[:2]
            feats[key] = {'dtype': 'image', 'shape': [int(h), int(w), 3], 'names': ['height', 'width', 'channels']}
    for name in ('timestamp',):
        feats[name] = {'dtype': 'float32', 'shape': [1], 'names': None}
    for name in ('frame_index', 'episode_index', 'index', 'task_index'):
        feats[name] = {'dtype': 'int64', 'shape': [1], 'names': None}
    return feats


def _data_table(data: dict[str, Any], features: dict[str, Any]):
    pa, _ = _pa()
    arrays, names = [], []
    image_type = pa.struct([('bytes', pa.binary()), ('path', pa.string())])
    for key, ft in features.items():
        values = data[key]
        if ft['dtype'] == 'image':
            arrays.append(pa.array([{'bytes': b, 'path': None} for b in values], type=image_type))
        elif ft['shape'] == [1]:
            arrays.append(pa.array(values, type=pa.from_numpy_dtype(np.dtype(ft['dtype']))))
        else:
            flat = pa.array(np.ascontiguousarray(values, np.float32).reshape(-1), type=pa.float32())
            arrays.append(pa.FixedSizeListArray.from_arrays(flat, ft['shape'][0]))
        names.append(key)
    return pa.Table.from_arrays(arrays, names=names)


def _write_parquet(path: Path, table) -> None:
    _, pq = _pa()
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)


def _write_tasks(path: Path, tasks: list[str]) -> None:
    """``meta/tasks.parquet`` as LeRobot's ``pandas.DataFrame({'task_index': ...}, index=tasks).to_parquet``
    writes it: the task strings are the (named) index, stored as a column with pandas' schema metadata."""
    pa, _ = _pa()
    pandas_meta = {'index_columns': ['task'], 'column_indexes': [], 'creator': {'library': 'pyarrow',
                                                                               'version': pa.__version__},
                   'columns': [{'name': 'task_index', 'field_name': 'task_index', 'pandas_type': 'int64',
                                'numpy_type': 'int64', 'metadata': None},
                               {'name': 'task', 'field_name': 'task', 'pandas_type': 'unicode',
                                'numpy_type': 'object', 'metadata': None}]}
    table = pa.table({'task_index': pa.array(range(len(tasks)), pa.int64()), 'task': pa.array(tasks, pa.string())})
    _write_parquet(path, table.replace_schema_metadata({b'pandas': json.dumps(pandas_meta).encode()}))


def _stats(values: np.ndarray) -> dict[str, list]:
    v = np.asarray(values, np.float64)
    return {'mean': np.nanmean(v, 0).tolist(), 'std': np.nanstd(v, 0).tolist(), 'min': np.nanmin(v, 0).tolist(),
            'max': np.nanmax(v, 0).tolist(), 'count': [int(len(v))]}


# ----------------------------------------------------------------------------------------------------------
# import


def read_info(root: str | Path) -> dict[str, Any]:
    """``meta/info.json`` of a LeRobot dataset, checked: a version LeRobot writes and the features used here."""
    path = Path(root) / 'meta' / 'info.json'
    try:
        info = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f'{path}: not a LeRobot dataset ({exc})') from exc
    version = str(info.get('codebase_version', ''))
    if not version.startswith(('v2.', 'v3.')):
        raise DatasetError(f'{path}: codebase_version {version!r}; this reads v2.x and v3.x')
    feats = info.get('features') or {}
    for key in ('observation.state', 'action'):
        ft = feats.get(key)
        if ft is None or ft.get('shape') != [len(JOINT_NAMES)]:
            raise DatasetError(f'{path}: feature {key!r} must have shape [{len(JOINT_NAMES)}], got '
                               f'{None if ft is None else ft.get("shape")}')
        if sorted(ft.get('names') or []) != sorted(JOINT_NAMES):
            raise DatasetError(f'{path}: feature {key!r} names {ft.get("names")}, need {list(JOINT_NAMES)}')
    videos = [k for k, ft in feats.items() if ft.get('dtype') == 'video']
    if videos:
        raise DatasetError(f'{path}: features {videos} are videos; no video decoder is installed here (export '
                           'them as images)')
    return info


def _columns(table, key: str, ft: dict, where: str) -> np.ndarray:
    if key not in table.column_names:
        raise DatasetError(f'{where}: no column {key!r} although meta/info.json lists it')
    col = table.column(key).combine_chunks()
    if ft.get('names') is not None and ft['shape'] != [1]:
        values = np.asarray(col.flatten().to_numpy(zero_copy_only=False), np.float64).reshape(len(col), -1)
        order = [list(ft['names']).index(j) for j in JOINT_NAMES]
        return np.ascontiguousarray(values[:, order])
    return col.to_numpy(zero_copy_only=False)


def import_lerobot(root: str | Path, out: str | Path, *, progress: bool = False) -> list[Path]:
    """One schema bag per episode of the LeRobot dataset ``root`` in ``out``/episode_NNN; returns the bags."""
    from tqdm import tqdm

    pa, pq = _pa()
    root, out = Path(root), Path(out)
    info = read_info(root)
    files = sorted((root / 'data').glob('*/*.parquet'))
    if not files:
        raise DatasetError(f'{root / "data"}: no parquet files')
    table = pa.concat_tables([pq.read_table(f) for f in files])
    feats = info['features']
    where = str(root / 'data')
    episode = _columns(table, 'episode_index', feats.get('episode_index', {'shape': [1]}), where)
    stamps = _columns(table, 'timestamp', feats.get('timestamp', {'shape': [1]}), where).astype(np.float64)
    state = _columns(table, 'observation.state', feats['observation.state'], where)
    velocity = _columns(table, 'observation.velocity', feats['observation.velocity'], where) \
        if 'observation.velocity' in feats else None
    action = _columns(table, 'action', feats['action'], where)
    topic = (feats['action'].get('info') or {}).get('topic', schema.VALVE_CMD)
    if topic not in (schema.VALVE_CMD, schema.RC_VALVE_CMD, schema.JOINT_TARGET):
        raise DatasetError(f'{root}/meta/info.json: action topic {topic!r} is not an action topic of the schema')
    images = {key: table.column(key).combine_chunks().field('bytes') for key in IMAGE_KEYS.values() if key in feats}
    starts = _start_times(root)
    written = []
    for e in tqdm(np.unique(episode), desc='import', unit='episode', disable=not progress):
        rows = np.flatnonzero(episode == e)
        path = out / f'episode_{int(e):03d}'
        with bagio.BagWriter(path) as bag:
            for i in rows:
                t = starts.get(int(e), 0.0) + float(stamps[i])
                qd = velocity[i] if velocity is not None and not np.isnan(velocity[i]).all() else None
                bag.write(schema.JOINT_STATES, bagio.make_joint_state(t, state[i], qd))
                if np.isnan(action[i]).any():  # no action within the alignment tolerance at this step
                    pass
                elif topic == schema.JOINT_TARGET:
                    bag.write(topic, bagio.make_joint_state(t, action[i]))
                else:
                    bag.write(topic, bagio.make_valve_command(t, np.rint(action[i]).astype(int).tolist()))
                for stream, key in IMAGE_KEYS.items():
                    if key in images:
                        rgb = _decode(images[key][int(i)].as_py(), f'{root}: {key} row {i}')
                        msg = bagio.make_compressed_image(t, rgb, fmt='png') if stream == 'camera' else \
                            bagio.make_image(t, rgb)
                        bag.write(schema.IMAGE_TOPICS[stream], msg)
        written.append(path)
    return written


def _start_times(root: Path) -> dict[int, float]:
    """episode -> the bag's first stamp [s] where an ExACT export recorded it (LeRobot timestamps start at 0)."""
    _, pq = _pa()
    out: dict[int, float] = {}
    for f in sorted((root / 'meta' / 'episodes').glob('*/*.parquet')):
        rows = pq.read_table(f).to_pylist()
        out.update({int(r['episode_index']): float(r['exact/start_time']) for r in rows if 'exact/start_time' in r})
    return out


def _decode(data: bytes | None, where: str) -> np.ndarray:
    if not data:
        raise DatasetError(f'{where}: no image bytes')
    bgr = cv2.imdecode(np.frombuffer(io.BytesIO(data).getbuffer(), np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DatasetError(f'{where}: cannot decode the image')
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
