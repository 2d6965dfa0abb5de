"""exact.workbench.data: bags -> checked segments; every input problem is an error or a warning with counts."""

import numpy as np
import pytest

from exact.data import bagio, schema
from exact.workbench.data import DataWarning, LoadOptions, dataset_from_arrays, load_bag, load_dataset

T0 = 1_700_000_000.0


def q_at(t):
    """A smooth joint trajectory (4,) at time t [s] (relative)."""
    return np.array([0.1 * np.sin(0.5 * t), 0.2 + 0.05 * t, 1.5 - 0.02 * t, 0.3 * np.cos(0.3 * t)])


def valve_at(k):
    return np.array([8190 + 3000 * np.sign(np.sin(0.1 * k)), 9000, 7000, 8190 + (k % 40) * 50], dtype=float)


def write_bag(path, n=60, js_times=None, vc_times=None, names=None, q_fn=q_at, valve=True, joints=True,
              payload=None, valve_fn=valve_at, js_log=None):
    """A small schema bag: joint states (optionally at other stamps / names / log times) and valve commands."""
    js_times = T0 + 0.1 * np.arange(n) if js_times is None else js_times
    vc_times = T0 + 0.1 * np.arange(n) if vc_times is None else vc_times
    with bagio.BagWriter(path, overwrite=True) as bag:
        if joints:
            for i, t in enumerate(js_times):
                msg = bagio.make_joint_state(t, q_fn(t - T0))
                if names is not None:
                    msg.name = list(names)
                bag.write(schema.JOINT_STATES, msg, None if js_log is None else int(js_log[i]))
        if valve:
            for k, t in enumerate(vc_times):
                bag.write(schema.VALVE_CMD, bagio.make_valve_command(t, valve_fn(k)))
        if payload is not None:
            Float64 = bagio.typestore().types['std_msgs/msg/Float64']
            for t, v in payload:
                bag.write('/excavator/payload', Float64(data=float(v)), log_time_ns=int(t * 1e9),
                          msgtype='std_msgs/msg/Float64')
    return path


def test_clean_bag_round_trips_positions_and_commands(tmp_path):
    path = write_bag(tmp_path / 'ok')
    warn = []
    segs = load_bag(path, LoadOptions(), warn)
    assert warn == [] and len(segs) == 1
    s = segs[0]
    assert len(s) == 60
    np.testing.assert_allclose(s.q[10], q_at(1.0), atol=1e-9)
    np.testing.assert_array_equal(s.valve[10], np.rint(valve_at(10)))
    np.testing.assert_allclose(s.velocity(0.1)[0], (q_at(0.1) - q_at(0.0)) / 0.1, atol=1e-8)


def test_missing_topic_and_wrong_joint_names_are_errors_naming_bag_and_topic(tmp_path):
    with pytest.raises(bagio.BagError, match=r'no_valve.*valve_cmd.*topic missing'):
        load_bag(write_bag(tmp_path / 'no_valve', valve=False))
    with pytest.raises(bagio.BagError, match=r'no_joints.*joint_states.*topic missing'):
        load_bag(write_bag(tmp_path / 'no_joints', joints=False))
    with pytest.raises(bagio.BagError, match=r'joint_states.*joint names .*j1.*missing'):
        load_bag(write_bag(tmp_path / 'names', names=['j1', 'j2', 'j3', 'j4']))
    # the same joints in another order are fine (reordered by name)
    segs = load_bag(write_bag(tmp_path / 'order', names=['bucket', 'stick', 'boom', 'swing'], q_fn=lambda t: q_at(t)))
    np.testing.assert_allclose(segs[0].q[5], q_at(0.5)[::-1], atol=1e-9)


def test_stamps_going_backwards_is_an_error(tmp_path):
    # recorded in this order (log times increase) but the header stamps of messages 20 and 21 are swapped
    t = T0 + 0.1 * np.arange(40)
    log = (t * 1e9).astype(np.int64)
    t[20], t[21] = t[21], t[20]
    with pytest.raises(bagio.BagError, match=r'not monotonic: 1 go backwards \(first: message 21'):
        load_bag(write_bag(tmp_path / 'back', n=40, js_times=t, js_log=log))


def test_duplicated_stamps_are_dropped_with_a_count(tmp_path):
    t = np.sort(np.concatenate([T0 + 0.1 * np.arange(50), [T0 + 1.0, T0 + 2.0, T0 + 3.0]]))
    warn = []
    segs = load_bag(write_bag(tmp_path / 'dup', js_times=t), LoadOptions(), warn)
    assert len(segs) == 1 and len(segs[0]) == 50
    assert any('dropped 3 of 53 messages (5.7%) with a duplicated header stamp' in w for w in warn)


def test_gap_splits_the_recording_and_nan_positions_are_dropped(tmp_path):
    t = T0 + 0.1 * np.arange(80)
    t = np.concatenate([t[:40], t[40:] + 1.0])  # 1 s gap
    warn = []
    segs = load_bag(write_bag(tmp_path / 'gap', n=80, js_times=t, vc_times=t), LoadOptions(), warn)
    assert [len(s) for s in segs] == [40, 40]
    assert [s.name for s in segs] == ['gap#0', 'gap#1']
    assert any('1.10 s gap without joint states' in w and 'split' in w for w in warn)

    def holes(tt):
        q = q_at(tt)
        if 3.0 < tt < 3.25:
            q[1] = np.nan
        return q
    warn = []
    segs = load_bag(write_bag(tmp_path / 'nan', n=60, q_fn=holes), LoadOptions(), warn)
    assert any('dropped 2 of 60 messages (3.3%) with non-finite positions' in w and "'boom'" in w for w in warn)
    # two missing samples at 0.1 s are a 0.3 s gap: split, nothing interpolated across it
    assert sum(len(s) for s in segs) == 58 and len(segs) == 2


def test_stale_valve_commands_and_short_pieces_are_dropped_with_counts(tmp_path):
    vc = T0 + 0.1 * np.concatenate([np.arange(20), np.arange(28, 60)])  # no command from 2.0 to 2.7 s
    warn = []
    segs = load_bag(write_bag(tmp_path / 'stale', vc_times=vc, valve_fn=lambda k: np.full(4, 8190.0)),
                    LoadOptions(max_gap=0.3, min_samples=20), warn)
    dropped = [w for w in warn if 'without a valve command within 0.3 s' in w]
    assert len(dropped) == 1 and 'dropped 6 of 60 samples (10.0%)' in dropped[0]
    assert [len(s) for s in segs] == [22, 32]
    warn = []
    segs = load_bag(tmp_path / 'stale', LoadOptions(max_gap=0.3, min_samples=25), warn)
    assert [len(s) for s in segs] == [32]
    assert any('dropped 22 samples in pieces shorter than 25 samples' in w for w in warn)


def test_valve_in_force_at_mid_step_whatever_the_stamp_offset(tmp_path):
    # commands stamped 30 ms after the joint states (a controller reacting to them): still command n for step n
    vc = T0 + 0.1 * np.arange(60) + 0.03
    segs = load_bag(write_bag(tmp_path / 'offset', vc_times=vc), LoadOptions())
    np.testing.assert_array_equal(segs[0].valve[10], np.rint(valve_at(10)))


def test_other_sampling_rate_is_resampled_onto_the_model_grid(tmp_path):
    t = T0 + 0.02 * np.arange(300)  # 50 Hz joint states, 10 Hz commands
    notes = []
    segs = load_bag(write_bag(tmp_path / 'fast', js_times=t), LoadOptions(), [], notes)
    assert any('50.0 Hz' in n and 'resampled' in n for n in notes)
    s = segs[0]
    np.testing.assert_allclose(np.diff(s.t), 0.1, atol=1e-6)
    np.testing.assert_allclose(s.q[7], q_at(0.7), atol=2e-5)


def test_out_of_range_valve_is_an_error(tmp_path):
    with pytest.raises(bagio.BagError, match=r'valve commands outside \[0, 16380\].*joint boom = 20000'):
        load_bag(write_bag(tmp_path / 'range', valve_fn=lambda k: np.array([8190, 20000, 8190, 8190.0])))


def test_payload_topic_optional_and_checked(tmp_path):
    pl = [(T0 + 0.1 * k, 0.01 * k) for k in range(60)]
    path = write_bag(tmp_path / 'pl', payload=pl)
    segs = load_bag(path, LoadOptions(payload_topic='/excavator/payload'))
    np.testing.assert_allclose(segs[0].payload[:5], [0, 0.01, 0.02, 0.03, 0.04], atol=1e-12)
    with pytest.raises(bagio.BagError, match='payload topic missing'):
        load_bag(write_bag(tmp_path / 'nopl'), LoadOptions(payload_topic='/excavator/payload'))


def test_dataset_split_skip_bad_and_warnings(tmp_path):
    for i in range(8):
        write_bag(tmp_path / 'bags' / f'ep_{i}', n=40)
    write_bag(tmp_path / 'bags' / 'ep_bad', valve=False)
    with pytest.raises(bagio.BagError, match='ep_bad'):
        load_dataset(tmp_path / 'bags')
    with pytest.warns(DataWarning, match=r'skipped ep_bad: topic missing .*valve_cmd'):
        ds = load_dataset(tmp_path / 'bags', LoadOptions(skip_bad=True))
    assert [s.name for s in ds.heldout] == ['ep_2', 'ep_5']
    assert len(ds.fit) == 6 and ds.samples('heldout') == 80
    one = load_dataset(tmp_path / 'bags' / 'ep_0', LoadOptions(holdout=0.25, min_samples=5))
    assert [len(s) for s in one.segments] == [30, 10] and one.segments[1].heldout
    assert any('last 25%' in n for n in one.notes)


def test_joint_limit_samples_are_marked():
    q = np.zeros((30, 4))
    q[:, 1] = np.linspace(0.5, 0.79, 30)  # boom runs into its limit 0.79 rad
    ds = dataset_from_arrays([(np.full((30, 4), 9000.0), q)], holdout=0.0, limits='machine')
    lim = ds.at_limit(ds.segments[0])
    assert lim[:, 1].sum() == 1 and lim[-1, 1] and not lim[:, [0, 2, 3]].any()
