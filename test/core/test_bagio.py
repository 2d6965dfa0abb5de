"""Bag I/O: round trips of every schema type, time alignment, and clear errors for broken bags."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from exact.data import bagio, schema
from exact.data.msgdefs import typestore

T0 = 1_700_000_000.0


def _write_episode(path, n=25, with_images=True, seed=0):
    rng = np.random.default_rng(seed)
    joints = rng.normal(size=(n, 4))
    valves = rng.integers(0, 16381, size=(n, 4))
    cams = rng.integers(0, 256, size=(n, 24, 32, 3), dtype=np.uint8)
    cams[:, :12] = 40  # some flat area so JPEG error stays small there
    with bagio.BagWriter(path) as w:
        for k in range(n):
            t = T0 + 0.1 * k
            w.write(schema.JOINT_STATES, bagio.make_joint_state(t, joints[k], joints[k] * 0.5))
            # valve commands stamped slightly later than the joints (jitter) but within tolerance
            w.write(schema.VALVE_CMD, bagio.make_valve_command(t + 0.003, valves[k]))
            if with_images:
                w.write(schema.CAMERA_FRONT, bagio.make_compressed_image(t, cams[k], fmt='png'))
                w.write(schema.ELEVATION_DIG, bagio.make_image(t, cams[k]))
    return joints, valves, cams


def test_episode_round_trip(tmp_path):
    joints, valves, cams = _write_episode(tmp_path / 'ep')
    ep = bagio.load_episode(tmp_path / 'ep')
    assert len(ep) == 25
    np.testing.assert_allclose(ep.t, T0 + 0.1 * np.arange(25), atol=1e-6)
    np.testing.assert_array_equal(ep.joints, joints)
    np.testing.assert_array_equal(ep.joint_velocities, joints * 0.5)
    np.testing.assert_array_equal(ep.valve, valves)
    assert ep.rc_valve is None and ep.joint_target is None
    np.testing.assert_array_equal(ep.images['camera'][7], cams[7])  # PNG is lossless
    np.testing.assert_array_equal(ep.images['dig'][24], cams[24])
    assert ep.unmatched[schema.VALVE_CMD] == 0


def test_directory_of_bags_and_topics(tmp_path):
    for i in range(3):
        _write_episode(tmp_path / 'set' / f'episode_{i:03d}', n=5 + i, with_images=False, seed=i)
    eps = bagio.load_episodes(tmp_path / 'set')
    assert [len(e) for e in eps] == [5, 6, 7]
    topics = bagio.bag_topics(eps[2].path)
    assert topics[schema.VALVE_CMD] == (schema.VALVE_COMMAND_TYPE, 7)


def _field_equal(a, b):
    if hasattr(a, '__dataclass_fields__'):
        return all(_field_equal(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    if isinstance(a, list):
        return len(a) == len(b) and all(_field_equal(x, y) for x, y in zip(a, b))
    return a == b


def sample_messages():
    """One message of every exact_msgs type and every standard type of the schema (rosbags objects)."""
    ts = typestore().types
    rng = np.random.default_rng(3)
    chunk = ts['exact_msgs/msg/ActionChunk'](
        header=bagio.header(T0, 'base_link'), mode=1, chunk_length=3, period=0.125,  # float32-exact values
        values=rng.normal(size=12).astype(np.float32), ensembled=rng.normal(size=4).astype(np.float32),
        inference_time=0.015625)
    status = ts['exact_msgs/msg/BridgeStatus'](
        header=bagio.header(T0 + 1), state=2, detail='watchdog: last command 0.31 s old', last_command_age=0.3125,
        last_sent=np.array([8190, 8190, 8190, 8190], dtype=np.uint16), frames_sent=2**40, commands_received=12,
        commands_clamped=3, commands_rejected=4, watchdog_trips=1, rc_frames_decoded=7, rc_state=1, rc_enable=True,
        rc_age=0.015625, takeovers=1, consent_losses=2, arms_refused=3, send_errors=0, receive_errors=0,
        foreign_valve_frames=0, source='0f1e', reject_reasons=['not_armed', 'foreign_source'],
        reject_counts=np.array([4, 1], dtype=np.uint64), frame_reject_reasons=['too_early'],
        frame_reject_counts=np.array([2], dtype=np.uint64))
    return [
        (schema.VALVE_CMD, schema.VALVE_COMMAND_TYPE, bagio.make_valve_command(T0, [0, 8190, 16380, 65535])),
        (schema.RC_VALVE_CMD, schema.VALVE_COMMAND_TYPE, bagio.make_valve_command(T0, [1, 2, 3, 4])),
        ('/exact/action_chunk', 'exact_msgs/msg/ActionChunk', chunk),
        ('/exact/bridge_status', 'exact_msgs/msg/BridgeStatus', status),
        (schema.JOINT_STATES, schema.JOINT_STATE_TYPE, bagio.make_joint_state(T0, [0.1, -0.2, 1.3, 2.0], [1, 2, 3, 4])),
        (schema.JOINT_TARGET, schema.JOINT_STATE_TYPE, bagio.make_joint_state(T0, [0.0, 0.5, 1.0, 1.5])),
        (schema.CAMERA_FRONT, schema.COMPRESSED_IMAGE_TYPE,
         bagio.make_compressed_image(T0, rng.integers(0, 255, (12, 16, 3), dtype=np.uint8))),
        (schema.ELEVATION_DIG, schema.IMAGE_TYPE,
         bagio.make_image(T0, rng.integers(0, 255, (6, 8, 3), dtype=np.uint8))),
        (schema.ELEVATION_DUMP, schema.IMAGE_TYPE, bagio.make_image(T0, np.zeros((6, 8, 3), dtype=np.uint8))),
        (schema.LIDAR_POINTS, schema.POINT_CLOUD_TYPE, bagio.make_point_cloud(T0, rng.normal(size=(50, 3)))),
    ]


def test_every_type_round_trip(tmp_path):
    msgs = sample_messages()
    with bagio.BagWriter(tmp_path / 'all') as w:
        for topic, msgtype, msg in msgs:
            w.write(topic, msg, msgtype=msgtype)
    got = {m.topic: m for m in bagio.iter_messages(tmp_path / 'all')}
    assert set(got) == {t for t, _, _ in msgs}
    for topic, msgtype, msg in msgs:
        assert got[topic].msgtype == msgtype
        assert _field_equal(msg, got[topic].msg), topic
    # decoders give back the arrays
    pc = got[schema.LIDAR_POINTS].msg
    np.testing.assert_array_equal(bagio.decode_point_cloud(pc), msgs[-1][2].data.view(np.float32).reshape(-1, 3))
    assert bagio.decode_image(got[schema.ELEVATION_DIG].msg).shape == (6, 8, 3)


def test_missing_topic_names_bag_and_topic(tmp_path):
    _write_episode(tmp_path / 'ep', n=3, with_images=False)
    with pytest.raises(bagio.BagError) as err:
        bagio.read_bag(tmp_path / 'ep', require=[schema.CAMERA_FRONT])
    assert str(tmp_path / 'ep') in str(err.value) and schema.CAMERA_FRONT in str(err.value)
    assert err.value.topic == schema.CAMERA_FRONT


def test_truncated_and_corrupt_bags(tmp_path):
    _write_episode(tmp_path / 'ep', n=10)
    mcap = next((tmp_path / 'ep').glob('*.mcap'))
    size = mcap.stat().st_size
    for keep in (size // 2, size - 10, 100):
        bad = tmp_path / f'cut{keep}'
        shutil.copytree(tmp_path / 'ep', bad)
        with open(next(bad.glob('*.mcap')), 'r+b') as f:
            f.truncate(keep)
        with pytest.raises(bagio.BagError, match=str(bad)):
            bagio.load_episode(bad)
    # garbage in the middle of the file
    bad = tmp_path / 'garbage'
    shutil.copytree(tmp_path / 'ep', bad)
    with open(next(bad.glob('*.mcap')), 'r+b') as f:
        f.seek(size // 3)
        f.write(b'\xff' * 2000)
    with pytest.raises(bagio.BagError, match=str(bad)):
        bagio.load_episode(bad)


def test_not_a_bag(tmp_path):
    with pytest.raises(bagio.BagError, match='no such bag'):
        bagio.load_episode(tmp_path / 'nope')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(bagio.BagError, match='metadata.yaml'):
        bagio.load_episode(tmp_path / 'empty')
    with pytest.raises(bagio.BagError, match='neither a bag'):
        bagio.bag_paths(tmp_path / 'empty')


def test_other_joint_names(tmp_path):
    ts = typestore().types
    js = ts[schema.JOINT_STATE_TYPE](header=bagio.header(T0), name=['a', 'b', 'c', 'd'],
                                     position=np.zeros(4), velocity=np.zeros(0), effort=np.zeros(0))
    with bagio.BagWriter(tmp_path / 'names') as w:
        w.write(schema.JOINT_STATES, js)
    with pytest.raises(bagio.BagError, match='missing') as err:
        bagio.load_episode(tmp_path / 'names')
    assert err.value.topic == schema.JOINT_STATES
    # a permutation of the right names is reordered, not refused
    js2 = ts[schema.JOINT_STATE_TYPE](header=bagio.header(T0), name=['bucket', 'stick', 'boom', 'swing'],
                                      position=np.array([4.0, 3, 2, 1]), velocity=np.zeros(0), effort=np.zeros(0))
    with bagio.BagWriter(tmp_path / 'perm') as w:
        w.write(schema.JOINT_STATES, js2)
    ep = bagio.load_episode(tmp_path / 'perm')
    np.testing.assert_array_equal(ep.joints[0], [1, 2, 3, 4])
    assert np.isnan(ep.joint_velocities).all()


def test_alignment_reports_unmatched(tmp_path):
    with bagio.BagWriter(tmp_path / 'gap') as w:
        for k in range(10):
            w.write(schema.JOINT_STATES, bagio.make_joint_state(T0 + 0.1 * k, [k, 0, 0, 0]))
            if k not in (4, 5):  # two valve commands missing
                w.write(schema.VALVE_CMD, bagio.make_valve_command(T0 + 0.1 * k, [8190 + k, 0, 0, 0]))
    ep = bagio.load_episode(tmp_path / 'gap')
    assert ep.unmatched[schema.VALVE_CMD] == 2
    assert np.isnan(ep.valve[4]).all() and np.isnan(ep.valve[5]).all()
    assert ep.valve[6, 0] == 8196


def test_writer_refuses_to_overwrite_and_unknown_topic(tmp_path):
    _write_episode(tmp_path / 'ep', n=2, with_images=False)
    with pytest.raises(bagio.BagError, match='exists'):
        bagio.BagWriter(tmp_path / 'ep')
    with bagio.BagWriter(tmp_path / 'x') as w, pytest.raises(bagio.BagError, match='not in the schema'):
        w.write('/some/topic', bagio.make_valve_command(T0, [0, 0, 0, 0]))


def test_valve_command_range_checked():
    with pytest.raises(ValueError, match='uint16'):
        bagio.make_valve_command(T0, [np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match='uint16'):
        bagio.make_valve_command(T0, [-1, 0, 0, 0])


def test_align_indices_nearest_within_tolerance():
    ref = np.array([0.0, 0.1, 0.2, 0.3])
    stamps = np.array([0.31, 0.09, 0.0, 0.5])
    idx = bagio.align_indices(ref, stamps, 0.02)
    assert idx.tolist() == [2, 1, -1, 0]
