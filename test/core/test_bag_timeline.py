"""One timeline check for every bag consumer (bagio.clean_timeline), and the action topic from the messages read.

Real bags on disk: every message 10x duplicated loads the steps of the clean bag and counts the duplicates; stamps
going backwards are an error naming the bag and the topic; a ``metadata.yaml`` that lies about the counts (or leaves
a topic out) still gives the real messages, and the actions come from /excavator/valve_cmd; a remote-control bag
uses /rc/valve_cmd and says so; the workbench reports duplicates through the same check; the trainer logs the
action topics and the bags with duplicates and writes them to metrics.json.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import yaml
from rosbags.rosbag2 import Reader
from test_train_dataset import T0, episode_signals, frame, tiny_config

from exact.data import bagio, schema
from exact.policy.training import dataset as D
from exact.workbench.data import LoadOptions, load_bag

torch.set_num_threads(1)

N = 155  # steps of the test episodes (10 Hz)
NEUTRAL = 8190.0  # what the remote control sends with the levers released


def write_episode(path, n: int = N, seed: int = 0, repeat: int = 1, valve: bool = True, rc: bool = False,
                  swap_valve_stamps: int | None = None) -> dict[str, np.ndarray]:
    """A reach bag (joint states, camera, valve commands and/or remote-control commands) of ``n`` steps.

    ``repeat``: every message is written that many times (same stamp, same bytes). ``swap_valve_stamps`` k: the
    header stamps of valve commands k and k + 1 are swapped while their log times stay in recording order (a
    clock that went backwards).
    """
    joints, valves, _ = episode_signals(n, seed)
    rc_values = np.full((n, 4), NEUTRAL)
    rc_values[:, 1] = NEUTRAL + 100 * np.arange(n) % 2000  # differs from the valve commands, and over time
    with bagio.BagWriter(path) as bag:
        for k in range(n):
            t = T0 + 0.1 * k
            ts = t + 0.002
            if swap_valve_stamps is not None and k in (swap_valve_stamps, swap_valve_stamps + 1):
                ts += 0.1 if k == swap_valve_stamps else -0.1
            log_ns = int(round((t + 0.002) * 1e9))
            img = frame(joints[k], 0)
            for _ in range(repeat):
                bag.write(schema.JOINT_STATES, bagio.make_joint_state(t, joints[k]))
                if valve:
                    bag.write(schema.VALVE_CMD, bagio.make_valve_command(ts, valves[k]), log_time_ns=log_ns)
                if rc:
                    bag.write(schema.RC_VALVE_CMD, bagio.make_valve_command(t + 0.003, rc_values[k]))
                bag.write(schema.CAMERA_FRONT, bagio.make_compressed_image(t, img, fmt='png'))
    return {'joints': joints, 'valve': valves, 'rc': rc_values}


def edit_metadata(path, counts: dict[str, int] | None = None, drop: tuple[str, ...] = (), total: int | None = None):
    """Make the bag's metadata.yaml lie: claim ``counts`` messages of some topics, leave ``drop`` topics out."""
    meta = path / 'metadata.yaml'
    doc = yaml.safe_load(meta.read_text())
    info = doc['rosbag2_bagfile_information']
    entries = []
    for e in info['topics_with_message_count']:
        name = e['topic_metadata']['name']
        if name in drop:
            continue
        if counts and name in counts:
            e['message_count'] = counts[name]
        entries.append(e)
    info['topics_with_message_count'] = entries
    if total is not None:
        info['message_count'] = total
        for f in info.get('files', []):
            f['message_count'] = total
    meta.write_text(yaml.safe_dump(doc))


def camera_config():
    return tiny_config(image_streams=('camera',))


def test_the_check_itself_drops_repeats_counts_differences_and_refuses_backwards_stamps(tmp_path):
    stamps = np.array([0.0, 0.1, 0.1, 0.1, 0.2, 0.3, 0.3])
    content = [b'a', b'b', b'b', b'c', b'd', b'e', b'e']
    keep, report = bagio.clean_timeline(tmp_path / 'bag', '/t', stamps, content)
    np.testing.assert_array_equal(keep, [0, 1, 4, 5])
    assert (report.messages, report.duplicates, report.differing, report.kept) == (7, 3, 1, 4)
    assert report.warning('bag') == ('bag [/t]: dropped 3 of 7 messages (42.9%) with a duplicated header stamp, '
                                     '1 of them with different values (kept the first)')
    keep, report = bagio.clean_timeline(tmp_path / 'bag', '/t', stamps[[0, 1, 4]])
    assert report.duplicates == 0 and report.warning('bag') is None and len(keep) == 3
    with pytest.raises(bagio.BagError, match=r'bag \[/t\]: header stamps are not monotonic: 1 go backwards \(first: '
                                             r'message 2 at t=0.050000 s after t=0.100000 s\)'):
        bagio.clean_timeline(tmp_path / 'bag', '/t', np.array([0.0, 0.1, 0.05, 0.2]))


def test_every_message_ten_times_loads_the_steps_of_the_clean_bag_and_counts_the_duplicates(tmp_path):
    sig = write_episode(tmp_path / 'clean')
    write_episode(tmp_path / 'dup10', repeat=10)
    assert bagio.bag_topics(tmp_path / 'dup10')[schema.JOINT_STATES][1] == 10 * N  # the files do hold 1550
    clean = D.load_episode_arrays(tmp_path / 'clean', camera_config())
    dup = D.load_episode_arrays(tmp_path / 'dup10', camera_config())
    assert len(clean) == N and len(dup) == N  # 155, not 1550
    np.testing.assert_array_equal(dup.actions, sig['valve'])
    np.testing.assert_array_equal(dup.joints, clean.joints)
    np.testing.assert_array_equal(dup.images, clean.images)
    assert clean.duplicates == {} and clean.warnings == []
    assert dup.duplicates == {schema.JOINT_STATES: 9 * N, schema.VALVE_CMD: 9 * N, schema.CAMERA_FRONT: 9 * N}
    assert f'dup10 [{schema.JOINT_STATES}]: dropped 1395 of 1550 messages (90.0%) with a duplicated header ' \
           f'stamp (kept the first)' in dup.warnings
    # the same on the bag layer that every consumer (evaluation, figures, ...) loads through
    ep = bagio.load_episode(tmp_path / 'dup10')
    assert len(ep) == N and ep.duplicates[schema.JOINT_STATES] == 1395 and ep.messages[schema.VALVE_CMD] == N


def test_stamps_going_backwards_are_an_error_naming_bag_and_topic(tmp_path):
    path = tmp_path / 'backwards'
    write_episode(path, swap_valve_stamps=40)
    pattern = (rf'{path}' + r' \[/excavator/valve_cmd\]: header stamps are not monotonic: 1 go backwards '
               r'\(first: message 41 at t=1700000004\.002000 s after t=1700000004\.102000 s\)')
    with pytest.raises(D.DatasetError, match=pattern) as err:
        D.load_episode_arrays(path, camera_config())
    assert err.value.topic == schema.VALVE_CMD and err.value.path == path
    with pytest.raises(bagio.BagError, match=pattern):
        bagio.load_episode(path)
    # the workbench reads through the same check
    with pytest.raises(bagio.BagError, match=pattern):
        load_bag(path)


def test_metadata_claiming_no_valve_commands_still_trains_on_them_and_says_so(tmp_path):
    path = tmp_path / 'lying'
    sig = write_episode(path, rc=True)
    edit_metadata(path, counts={schema.VALVE_CMD: 0, schema.JOINT_STATES: 0})
    with Reader(path) as claimed:  # what rosbags is told
        assert {c.topic: c.msgcount for c in claimed.connections}[schema.VALVE_CMD] == 0
    assert bagio.bag_topics(path)[schema.VALVE_CMD][1] == N  # what the files hold
    arrays = D.load_episode_arrays(path, camera_config())
    assert arrays.action_topic == schema.VALVE_CMD and len(arrays) == N
    np.testing.assert_array_equal(arrays.actions, sig['valve'])
    assert not np.all(arrays.actions == NEUTRAL)

    # a metadata file that leaves the topic out and claims no messages at all: the files still give them
    left_out = tmp_path / 'left_out'
    write_episode(left_out, rc=True)
    edit_metadata(left_out, counts={schema.RC_VALVE_CMD: 0, schema.CAMERA_FRONT: 0}, drop=(schema.VALVE_CMD,),
                  total=0)
    arrays = D.load_episode_arrays(left_out, camera_config())
    assert arrays.action_topic == schema.VALVE_CMD
    np.testing.assert_array_equal(arrays.actions, sig['valve'])
    assert D.data_summary([arrays])['action_topics'] == {schema.VALVE_CMD: 1}


def test_a_remote_control_bag_uses_rc_valve_cmd_and_says_so(tmp_path):
    sig = write_episode(tmp_path / 'rc_only', valve=False, rc=True)
    arrays = D.load_episode_arrays(tmp_path / 'rc_only', camera_config())
    assert arrays.action_topic == schema.RC_VALVE_CMD
    np.testing.assert_array_equal(arrays.actions, sig['rc'])
    assert D.data_log_lines([arrays]) == [f'actions of 1 episode from {schema.RC_VALVE_CMD}: rc_only']
    # with both, /excavator/valve_cmd wins; with neither, the error names the bag and the preferred topic
    assert D.choose_action_topic('valve', {schema.VALVE_CMD: 3, schema.RC_VALVE_CMD: 50}) == schema.VALVE_CMD
    assert D.choose_action_topic('valve', {schema.VALVE_CMD: 0, schema.RC_VALVE_CMD: 50}) == schema.RC_VALVE_CMD
    assert D.choose_action_topic('joint', {schema.RC_VALVE_CMD: 50}) is None
    write_episode(tmp_path / 'no_actions', valve=False)
    with pytest.raises(D.DatasetError, match=r'no_actions \[/excavator/valve_cmd\]: topic missing: needed for the '
                                             r'actions'):
        D.load_episode_arrays(tmp_path / 'no_actions', camera_config())


def test_workbench_counts_duplicates_through_the_same_check(tmp_path):
    write_episode(tmp_path / 'dup3', n=60, repeat=3)
    warn: list[str] = []
    segs = load_bag(tmp_path / 'dup3', LoadOptions(), warn)
    assert sum(len(s) for s in segs) == 60
    assert f'dup3 [{schema.VALVE_CMD}]: dropped 120 of 180 messages (66.7%) with a duplicated header stamp ' \
           f'(kept the first)' in warn
    assert any(w.startswith(f'dup3 [{schema.JOINT_STATES}]: dropped 120 of 180') for w in warn)
    # same stamp, other content: dropped too (the first kept), and counted as different
    path = tmp_path / 'other_content'
    with bagio.BagWriter(path) as bag:
        for k in range(60):
            t = T0 + 0.1 * k
            bag.write(schema.JOINT_STATES, bagio.make_joint_state(t, [0.0, 0.1 * k, 1.0, 0.2]))
            if k == 30:
                bag.write(schema.JOINT_STATES, bagio.make_joint_state(t, [0.5, 0.5, 0.5, 0.5]))
            bag.write(schema.VALVE_CMD, bagio.make_valve_command(t, [8190, 9000, 8190, 7000]))
    warn = []
    segs = load_bag(path, LoadOptions(), warn)
    assert warn == [f'other_content [{schema.JOINT_STATES}]: dropped 1 of 61 messages (1.6%) with a duplicated '
                    f'header stamp, 1 of them with different values (kept the first)']
    np.testing.assert_allclose(segs[0].q[30], [0.0, 3.0, 1.0, 0.2])
    ep = bagio.load_episode(path)
    assert ep.timeline[schema.JOINT_STATES].differing == 1 and ep.duplicates == {schema.JOINT_STATES: 1}


def test_trainer_logs_and_records_action_topics_and_duplicates(tmp_path, capsys):
    from exact.policy.training.train import train

    data = tmp_path / 'bags'
    write_episode(data / 'episode_000', n=30, seed=0)
    write_episode(data / 'episode_001', n=30, seed=1, repeat=10)
    write_episode(data / 'episode_002', n=30, seed=2, valve=False, rc=True)
    write_episode(data / 'episode_003', n=30, seed=3)
    result = train(tiny_config(), 'reach', data, tmp_path / 'run', steps=2, val_every=1, threads=1, progress=False)
    log = capsys.readouterr().err
    assert ('exact train: actions of 3 episodes from /excavator/valve_cmd: episode_000, episode_001, episode_003'
            in log)
    assert 'exact train: actions of 1 episode from /rc/valve_cmd: episode_002' in log
    assert ('exact train: warning: episode_001 [/excavator/joint_states]: dropped 270 of 300 messages (90.0%) '
            'with a duplicated header stamp' in log)
    metrics = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert metrics['action_topics'] == {schema.VALVE_CMD: 3, schema.RC_VALVE_CMD: 1}
    assert metrics['episode_action_topics']['episode_002'] == schema.RC_VALVE_CMD
    assert metrics['duplicates_dropped'] == {'episode_001': {schema.JOINT_STATES: 270, schema.VALVE_CMD: 270,
                                                             schema.CAMERA_FRONT: 270}}
    assert metrics['train_samples'] == 90 and metrics['val_samples'] == 30  # 30 steps each, not 300
    assert result.metrics['action_topics'] == metrics['action_topics']
