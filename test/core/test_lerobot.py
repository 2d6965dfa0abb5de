"""LeRobot datasets: schema bags -> the LeRobotDataset v3.0 layout -> bags again.

LeRobot itself (torch, torchvision, datasets, PyAV, huggingface_hub) is not installed here, so the export is
checked against the format as LeRobot's ``lerobot.datasets.utils`` defines it (``create_empty_dataset_info``'s keys,
the path templates, ``get_hf_features_from_features``' column types, the episodes' index ranges, the pandas-indexed
tasks table) and read back by the import into bags whose arrays equal the originals.
"""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from test_train_dataset import write_bags

from exact import cli
from exact.constants import JOINT_NAMES
from exact.data import bagio, lerobot, schema

#: the keys of LeRobot's info.json (create_empty_dataset_info) this export fills
INFO_KEYS = {'codebase_version', 'robot_type', 'total_episodes', 'total_frames', 'total_tasks', 'chunks_size',
             'data_files_size_in_mb', 'video_files_size_in_mb', 'fps', 'splits', 'data_path', 'video_path',
             'features'}
#: LeRobot's default features, present in every dataset
DEFAULT_FEATURES = {'timestamp': 'float32', 'frame_index': 'int64', 'episode_index': 'int64', 'index': 'int64',
                    'task_index': 'int64'}
IMAGE = pa.struct([('bytes', pa.binary()), ('path', pa.string())])  # datasets.Image()'s arrow storage


@pytest.fixture(scope='module')
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp('lerobot')
    originals = write_bags(root / 'bags')  # 24, 30, 36 steps; camera, dig, dump; valve and joint target
    info = lerobot.export_lerobot(root / 'bags', root / 'ds', 'reach the cone')
    return root, originals, info


def _arrow_type(ft: dict) -> pa.DataType:
    """The arrow type of a LeRobot feature (get_hf_features_from_features: Value, Sequence(length), Image)."""
    if ft['dtype'] == 'image':
        return IMAGE
    value = pa.from_numpy_dtype(np.dtype(ft['dtype']))
    return value if ft['shape'] == [1] else pa.list_(value, ft['shape'][0])


def test_the_export_has_the_lerobot_v3_layout(exported):
    root, originals, info = exported
    ds = root / 'ds'
    on_disk = json.loads((ds / 'meta' / 'info.json').read_text())
    assert on_disk == info and set(info) == INFO_KEYS and info['codebase_version'] == 'v3.0'
    assert info['total_episodes'] == 3 and info['total_frames'] == 24 + 30 + 36 and info['fps'] == 10
    assert info['splits'] == {'train': '0:3'} and info['video_path'] is None
    data = pq.read_table(ds / info['data_path'].format(chunk_index=0, file_index=0))
    feats = info['features']
    assert set(feats) == set(data.column_names)
    for key, dtype in DEFAULT_FEATURES.items():
        assert feats[key] == {'dtype': dtype, 'shape': [1], 'names': None}, key
    for key, ft in feats.items():
        assert data.schema.field(key).type == _arrow_type(ft), key
    for key in ('observation.state', 'observation.velocity', 'action'):
        assert feats[key]['names'] == list(JOINT_NAMES)
    assert feats['action']['info'] == {'unit': 'counts', 'topic': schema.VALVE_CMD}
    assert feats['observation.images.front']['shape'] == list(bagio.load_episode(
        root / 'bags' / 'episode_000').images['camera'][0].shape)
    assert data.column('index').to_pylist() == list(range(90))
    episodes = pq.read_table(ds / 'meta/episodes/chunk-000/file-000.parquet').to_pylist()
    assert [(e['episode_index'], e['length'], e['dataset_from_index'], e['dataset_to_index']) for e in episodes] == [
        (0, 24, 0, 24), (1, 30, 24, 54), (2, 36, 54, 90)]
    assert all(e['tasks'] == ['reach the cone'] and e['data/chunk_index'] == e['data/file_index'] == 0
               for e in episodes)
    frame_index = np.asarray(data.column('frame_index'))
    for e in episodes:
        rows = slice(e['dataset_from_index'], e['dataset_to_index'])
        assert np.all(np.asarray(data.column('episode_index'))[rows] == e['episode_index'])
        assert frame_index[rows].tolist() == list(range(e['length']))
    tasks = pq.read_table(ds / 'meta' / 'tasks.parquet')
    pandas_meta = json.loads(tasks.schema.metadata[b'pandas'])
    assert pandas_meta['index_columns'] == ['task']  # pandas.read_parquet gives a DataFrame indexed by the task
    assert tasks.to_pylist() == [{'task_index': 0, 'task': 'reach the cone'}]
    stats = json.loads((ds / 'meta' / 'stats.json').read_text())
    assert stats['action']['mean'] == pytest.approx(np.concatenate([o['valve'] for o in originals]).mean(0))


def test_import_gives_back_the_bags(exported, tmp_path):
    root, originals, _ = exported
    bags = lerobot.import_lerobot(root / 'ds', tmp_path / 'back')
    assert [b.name for b in bags] == ['episode_000', 'episode_001', 'episode_002']
    for bag, original in zip(bags, originals):
        a = bagio.load_episode(root / 'bags' / bag.name)
        b = bagio.load_episode(bag)
        assert np.allclose(b.t, a.t, atol=1e-5)
        assert np.allclose(b.joints, original['joints'], atol=1e-6) and np.array_equal(b.valve, original['valve'])
        for stream in ('camera', 'dig', 'dump'):
            assert all(np.array_equal(b.images[stream][i], a.images[stream][i]) for i in range(len(a))), stream


def test_bad_datasets_are_refused_naming_file_and_feature(exported, tmp_path):
    root, _, info = exported
    with pytest.raises(lerobot.DatasetError, match='exists already'):
        lerobot.export_lerobot(root / 'bags', root / 'ds', 'again')
    with pytest.raises(lerobot.DatasetError, match=r'info.json: not a LeRobot dataset'):
        lerobot.import_lerobot(tmp_path, tmp_path / 'out')
    cases = {'codebase_version': ({'codebase_version': 'v1.6'}, "codebase_version 'v1.6'"),
             'names': ({'features': {**info['features'], 'action': {**info['features']['action'],
                                                                     'names': ['a', 'b', 'c', 'd']}}},
                       "feature 'action' names"),
             'video': ({'features': {**info['features'], 'observation.images.front': {
                 'dtype': 'video', 'shape': [24, 32, 3], 'names': None}}}, 'are videos')}
    for name, (change, message) in cases.items():
        bad = tmp_path / name / 'meta'
        bad.mkdir(parents=True)
        (bad / 'info.json').write_text(json.dumps({**info, **change}))
        with pytest.raises(lerobot.DatasetError, match=message):
            lerobot.read_info(bad.parent)


def test_the_command_line_exports_and_imports(tmp_path, capsys):
    write_bags(tmp_path / 'bags', lengths=(12,), streams=('camera',))
    assert cli.main(['dataset', 'export', str(tmp_path / 'bags'), '--task', 'reach', '--out',
                     str(tmp_path / 'ds'), '--no-progress']) == 0
    assert 'exported 1 episode (12 frames)' in capsys.readouterr().out
    assert cli.main(['dataset', 'import', str(tmp_path / 'ds'), '--out', str(tmp_path / 'back'),
                     '--no-progress']) == 0
    assert 'imported 1 episode into' in capsys.readouterr().out
    assert len(bagio.load_episode(tmp_path / 'back' / 'episode_000')) == 12
    assert cli.main(['dataset', 'import', str(tmp_path / 'nothing'), '--out', str(tmp_path / 'x')]) == 1
    assert 'exact dataset import: ' in capsys.readouterr().err
