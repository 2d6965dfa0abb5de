"""bag_player and recorder on real DDS (localhost): playing bags/reach, recording a live graph, surviving SIGKILL.

Process tests start the installed console scripts with every topic remapped under a namespace of the test's own;
the player waits for its subscribers, so nothing is lost to discovery. Timing is checked loosely: the player is
never early, so only a lower bound on the playback span is tight.
"""

from __future__ import annotations

import signal
import subprocess
import time
import uuid
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CompressedImage, JointState

from exact.constants import NEUTRAL
from exact.data import bagio, schema
from exact.io import recording
from exact.io.rawbag import Playback, header_stamp_ns, iter_raw
from exact.io.recording import StreamingBagWriter, parse_topics, recover_bag, unfinished_mcap
from exact_msgs.msg import ValveCommand
from exact_ros.convert import compressed_image_msg, from_time, joint_state_msg, message_class, valve_msg
from exact_ros.nodes import bag_player, recorder
from exact_ros.nodes.recorder import Recorder
from exact_ros.nodes.sim_excavator import SimExcavator
from rosutil import ROOT, RosContext, start_node

REACH = ROOT / 'bags' / 'reach'
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def remaps(ns: str, topics) -> list[str]:
    return [a for t in topics for a in ('-r', f'{t}:={ns}{t}')]


def stop(proc: subprocess.Popen, sig=signal.SIGTERM) -> str:
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def test_player_plays_reach_at_rate_2_with_clock_while_a_recorder_records_it(tmp_path):
    ns = f'/bp{uuid.uuid4().hex[:10]}'
    topics = bagio.bag_topics(REACH)
    args = remaps(ns, [*topics, '/clock'])
    out_bag = tmp_path / 'rerecorded'
    rec = start_node('exact_ros', 'recorder', *args, '-p', f'output:={out_bag}')
    player = None
    got: dict[str, list[tuple[float, int]]] = defaultdict(list)  # topic -> (arrival [s], stamp [ns])
    clock: list[float] = []
    try:
        with RosContext() as ros:
            node = ros.node('player_test')
            for topic, (msgtype, _) in topics.items():
                def on_msg(data: bytes, topic=topic) -> None:
                    got[topic].append((time.monotonic(), header_stamp_ns(data)))
                node.create_subscription(message_class(msgtype), f'{ns}{topic}', on_msg, RELIABLE, raw=True)
            node.create_subscription(Clock, f'{ns}/clock', lambda m: clock.append(from_time(m.clock)), RELIABLE)
            player = start_node('exact_ros', 'bag_player', *args, '-p', f'bag:={REACH}', '-p', 'rate:=2.0',
                                '-p', 'publish_clock:=true', '-p', 'wait_for_subscribers:=2')
            total = sum(n for _, n in topics.values())
            ros.spin_until(lambda: player.poll() is not None, 60, 'the player to finish')
            player_out = stop(player)
            assert player.returncode == 0, player_out
            ros.spin_until(lambda: sum(map(len, got.values())) >= total, 10, f'{total} messages')
    finally:
        rec_out = stop(rec)
        if player is not None and player.poll() is None:
            stop(player, signal.SIGKILL)
    assert f'pass 1: {total} messages published' in player_out, player_out
    recorded = bagio.read_bag(REACH)
    for topic, series in recorded.items():
        stamps = [s for _, s in got[topic]]
        assert len(stamps) == len(series), topic
        assert stamps == [m.stamp_ns for m in iter_raw(REACH, [topic])], topic  # as recorded, in order
    arrival = np.array([a for a, _ in got[schema.JOINT_STATES]])
    span_bag = (recorded[schema.JOINT_STATES].log_times_ns[-1] - recorded[schema.JOINT_STATES].log_times_ns[0]) * 1e-9
    span = arrival[-1] - arrival[0]
    print(f'bags/reach at rate 2: {span:.2f} s for {span_bag:.2f} s recorded, {len(clock)} /clock messages')
    assert 0.95 * span_bag / 2 <= span <= 3.0 * span_bag / 2  # never early; late only under heavy load
    steps = np.diff(arrival)
    assert np.median(steps) == pytest.approx(0.05, abs=0.03)  # 0.1 s steps at rate 2
    assert clock and np.all(np.diff(clock) >= 0)
    assert clock[0] == pytest.approx(1_700_000_000.0, abs=1e-3) and clock[-1] == pytest.approx(1_700_000_015.4,
                                                                                                abs=1e-3)
    # the recorder, stopped with SIGTERM, finalised a normal bag holding the same messages under the schema names
    assert rec.returncode == 0, rec_out
    assert unfinished_mcap(out_bag) is None and (out_bag / 'metadata.yaml').is_file()
    assert {t: n for t, (_, n) in bagio.bag_topics(out_bag).items()} == {t: n for t, (_, n) in topics.items()}
    ep, orig = bagio.load_episode(out_bag), bagio.load_episode(REACH)
    np.testing.assert_array_equal(ep.t, orig.t)
    np.testing.assert_array_equal(ep.joints, orig.joints)
    np.testing.assert_array_equal(ep.valve, orig.valve)
    np.testing.assert_array_equal(ep.images['camera'][7], orig.images['camera'][7])


def test_player_loops_until_stopped_and_plays_selected_topics(tmp_path):
    bag = tmp_path / 'tiny'
    with bagio.BagWriter(bag) as w:
        for k in range(5):
            w.write(schema.JOINT_STATES, bagio.make_joint_state(100.0 + 0.05 * k, [0.1 * k, 0.5, 1.5, 1.5]))
            w.write(schema.VALVE_CMD, bagio.make_valve_command(100.0 + 0.05 * k, [NEUTRAL] * 4))
    ns = f'/bl{uuid.uuid4().hex[:10]}'
    got: list[JointState] = []
    valves: list[ValveCommand] = []
    with RosContext() as ros:
        node = ros.node('loop_test')
        node.create_subscription(JointState, f'{ns}{schema.JOINT_STATES}', got.append, RELIABLE)
        node.create_subscription(ValveCommand, f'{ns}{schema.VALVE_CMD}', valves.append, RELIABLE)
        player = start_node('exact_ros', 'bag_player', *remaps(ns, [schema.JOINT_STATES, schema.VALVE_CMD]),
                            '-p', f'bag:={bag}', '-p', 'loop:=true', '-p', 'wait_for_subscribers:=1',
                            '-p', f'topics:=[{schema.JOINT_STATES}]', '-p', 'timing:=stamp')
        try:
            ros.spin_until(lambda: len(got) >= 12, 30, 'three passes of the joint states')
        finally:
            out = stop(player, signal.SIGINT)
        n_valves = len(valves)
    assert player.returncode == 0, out
    assert n_valves == 0  # not selected
    positions = [round(m.position[0], 6) for m in got[:12]]
    assert positions == [0.0, 0.1, 0.2, 0.3, 0.4] * 2 + [0.0, 0.1]


def test_recorder_records_a_live_graph_that_load_episode_reads(tmp_path):
    ns = f'/rl{uuid.uuid4().hex[:10]}'
    cli = ['--ros-args', *remaps(ns, schema.TOPICS)]
    out_bag = tmp_path / 'live' / 'episode_000'
    with RosContext() as ros:
        sim = SimExcavator(context=ros.context, cli_args=cli, parameter_overrides=[
            Parameter('valve_model', value='paper_linear'), Parameter('sensors', value='render'),
            Parameter('resolution', value=[48, 64]), Parameter('lidar_beams', value=[8, 64]),
            Parameter('lidar_every', value=5)])  # Eq. 1: no encoder noise, the swing moves monotonically
        rec = Recorder(context=ros.context, cli_args=cli,
                       parameter_overrides=[Parameter('output', value=str(out_bag))])
        for n in (sim, rec):
            ros.executor.add_node(n)
            ros.nodes.append(n)
        test = ros.node('live_test')
        pub = test.create_publisher(ValveCommand, f'{ns}{schema.VALVE_CMD}', 10)
        clock = test.get_clock()
        sent = []

        def send() -> None:
            sent.append(clock.now().nanoseconds * 1e-9)
            pub.publish(valve_msg([NEUTRAL + 2000, NEUTRAL - 2000, NEUTRAL, NEUTRAL], sent[-1]))

        test.create_timer(0.1, send)
        ros.spin_until(lambda: rec.counts[schema.JOINT_STATES] >= 15 and rec.counts[schema.LIDAR_POINTS] >= 2,
                       30, '15 recorded joint states and 2 clouds')
        subs = {t: reliable for t, (_, reliable) in rec.subscriptions_by_topic.items()}
        rec.close()
    assert subs[schema.JOINT_STATES] and subs[schema.VALVE_CMD]  # reliable publishers: reliable subscription
    assert not subs[schema.CAMERA_FRONT] and not subs[schema.ELEVATION_DIG]  # sensor QoS: best effort
    assert set(subs) == {schema.JOINT_STATES, schema.VALVE_CMD, schema.OIL_TEMPERATURE, schema.PAYLOAD,
                         schema.CAMERA_FRONT,
                         schema.LIDAR_POINTS, schema.ELEVATION_DIG, schema.ELEVATION_DUMP, schema.TF,
                         schema.TF_STATIC}  # no publisher: no subscription
    assert subs[schema.OIL_TEMPERATURE]  # reliable
    ep = bagio.load_episode(out_bag, require=list(subs))
    assert len(ep) >= 15 and np.all(np.diff(ep.t) > 0)
    oil = bagio.read_bag(out_bag, [schema.OIL_TEMPERATURE])[schema.OIL_TEMPERATURE]
    assert oil.msgtype == schema.TEMPERATURE_TYPE and len(oil) >= 14  # (the last step's may be in flight)
    assert {m.temperature for m in oil.values} == {50.0}  # a warm machine: held at the thermostat
    payload = bagio.read_bag(out_bag, [schema.PAYLOAD])[schema.PAYLOAD]
    assert payload.msgtype == schema.FLOAT64_TYPE and len(payload) >= 14 and subs[schema.PAYLOAD]
    assert {m.data for m in payload.values} == {0.0}  # the bucket holds no soil in this graph
    assert ep.images['camera'][3].shape == (48, 64, 3) and ep.images['dig'][3].shape == (48, 64, 3)
    # the test's 10 Hz commands, not synchronised with the sim: from the first one the recorder got (it subscribes
    # once it discovers the publisher) every one sent is in the bag, none lost in between (how many align to a joint
    # state within 0.05 s depends on the load), and the aligned ones are what was sent
    stamps = bagio.read_bag(out_bag, [schema.VALVE_CMD])[schema.VALVE_CMD].stamps
    sent = np.asarray(sent)
    between = sent[(sent >= stamps[0] - 1e-6) & (sent <= stamps[-1] + 1e-6)]
    assert len(stamps) >= 5 and len(stamps) == len(between) and np.allclose(stamps, between, rtol=0, atol=1e-6)
    aligned = ep.valve[np.isfinite(ep.valve[:, 0])]
    assert len(aligned) and np.all(aligned == [NEUTRAL + 2000, NEUTRAL - 2000, NEUTRAL, NEUTRAL])
    assert ep.unmatched[schema.CAMERA_FRONT] <= 2  # same stamps as the joints; best effort: the ends may miss
    assert np.all(np.diff(ep.joints[:, 0]) <= 0) and ep.joints[-1, 0] < ep.joints[0, 0]  # swing moves (V > 8190)


def test_a_killed_recorder_loses_at_most_one_second_and_recover_rebuilds_the_bag(tmp_path):
    ns = f'/rk{uuid.uuid4().hex[:10]}'
    out_bag = tmp_path / 'killed'
    proc = start_node('exact_ros', 'recorder', *remaps(ns, schema.TOPICS), '-p', f'output:={out_bag}',
                      '-p', f'topics:=[{schema.JOINT_STATES}, {schema.CAMERA_FRONT}]')
    sent: list[float] = []
    image = np.random.default_rng(3).integers(0, 256, (60, 80, 3), dtype=np.uint8)
    try:
        with RosContext() as ros:
            node = ros.node('kill_test')
            js_pub = node.create_publisher(JointState, f'{ns}{schema.JOINT_STATES}', 10)
            cam_pub = node.create_publisher(CompressedImage, f'{ns}{schema.CAMERA_FRONT}', 10)
            ros.spin_until(lambda: js_pub.get_subscription_count() and cam_pub.get_subscription_count(), 20,
                           'the recorder to subscribe')

            def tick() -> None:
                t = node.get_clock().now().nanoseconds * 1e-9
                js_pub.publish(joint_state_msg([0.001 * len(sent), 0.5, 1.5, 1.5], t))
                cam_pub.publish(compressed_image_msg(image, t))
                sent.append(t)

            node.create_timer(0.05, tick)
            t_end = time.monotonic() + 2.5
            ros.spin_until(lambda: time.monotonic() > t_end, 10, 'the recording to run 2.5 s')
            t_kill = time.time()
            proc.kill()  # SIGKILL: no chance to close the bag
            proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    assert unfinished_mcap(out_bag) is not None and not (out_bag / 'metadata.yaml').exists()
    with pytest.raises(bagio.BagError):
        bagio.load_episode(out_bag)
    report = recover_bag(out_bag)
    print(report.summary())
    ep = bagio.load_episode(out_bag, require=[schema.CAMERA_FRONT])
    n = len(ep)
    np.testing.assert_allclose(ep.t, sent[:n], atol=1e-6)  # a prefix of what was sent: nothing missing inside it
    lost = [t for t in sent[n:] if t <= t_kill]
    print(f'killed recorder: {n} of {len(sent)} joint states recovered, last {t_kill - ep.t[-1]:.3f} s before the '
          f'kill; {report.discarded_bytes} truncated bytes dropped')
    assert ep.t[-1] >= t_kill - 1.0, (t_kill - ep.t[-1], lost)
    assert report.counts[schema.JOINT_STATES] == n and not report.had_footer
    assert ep.images['camera'][n - 1].shape == (60, 80, 3)


def _snapshot(src: Path, dst: Path, cut: int | None = None) -> Path:
    """Copy unfinished bag ``src`` as a killed process would leave it, optionally cut to ``cut`` bytes."""
    dst.mkdir()
    (mcap,) = src.glob('*.mcap')
    data = mcap.read_bytes()
    (dst / f'{dst.name}.mcap').write_bytes(data if cut is None else data[:cut])
    return dst


def test_recover_keeps_every_flushed_chunk_and_drops_a_truncated_tail(tmp_path):
    live = tmp_path / 'live'
    w = StreamingBagWriter(live)
    sizes = []
    for k in range(30):
        w.write(schema.JOINT_STATES, bagio.make_joint_state(50.0 + 0.1 * k, [0.01 * k, 0.5, 1.5, 1.5]))
        if k in (9, 19):
            assert w.flush()
            sizes.append(w.mcap_path.stat().st_size)
    # messages 20..29 are pending in memory: a kill now loses them
    clean = _snapshot(live, tmp_path / 'clean')  # killed here: two chunks on disk, 10 messages pending
    cut = _snapshot(live, tmp_path / 'cut', cut=(sizes[0] + sizes[1]) // 2)  # killed writing the second chunk
    w.close()
    report = recover_bag(clean, keep_partial=True)
    assert report.counts == {schema.JOINT_STATES: 20} and report.chunks == 2 and report.discarded_bytes == 0
    assert report.partial is not None and report.partial.is_dir()
    ep = bagio.load_episode(clean)
    np.testing.assert_allclose(ep.t, 50.0 + 0.1 * np.arange(20))
    report = recover_bag(cut)
    assert report.counts == {schema.JOINT_STATES: 10} and report.chunks == 1
    assert report.discarded_bytes == (sizes[0] + sizes[1]) // 2 - sizes[0]  # the torn chunk, nothing else
    assert len(bagio.load_episode(cut)) == 10 and not (tmp_path / 'cut.partial').exists()
    with pytest.raises(bagio.BagError, match='finished bag'):
        recover_bag(live)  # closed normally: nothing to recover
    assert recording.main(['recover', str(live)]) == 1  # the command line says so too
    assert len(bagio.load_episode(live)) == 30


def test_recorder_and_player_parameters(tmp_path):
    for name, module in (('recorder', recorder), ('bag_player', bag_player)):
        params = yaml.safe_load((ROOT / 'params' / 'ros' / f'{name}.yaml').read_text())[name]['ros__parameters']
        assert set(params) == {n for n, *_ in module.PARAMETERS}, name
    p = {n: d for n, d, _ in recorder.PARAMETERS}
    assert recorder.check_parameters({**p, 'output': str(tmp_path / 'x')}) == schema.TOPICS
    with pytest.raises(ValueError, match='output'):
        recorder.check_parameters(p)
    with pytest.raises(ValueError, match='not a schema topic'):
        recorder.check_parameters({**p, 'output': 'x', 'topics': ['/tf']})
    assert parse_topics(['/exact/bridge_status=exact_msgs/msg/BridgeStatus']) == {
        '/exact/bridge_status': schema.BRIDGE_STATUS_TYPE}
    (tmp_path / 'crashed').mkdir()
    (tmp_path / 'crashed' / 'crashed.mcap').write_bytes(b'\x89MCAP0\r\n')
    with pytest.raises(ValueError, match='unfinished recording'):
        recorder.check_parameters({**p, 'output': str(tmp_path / 'crashed')})
    q = {n: d for n, d, *_ in bag_player.PARAMETERS}
    with pytest.raises(ValueError, match='bag'):
        bag_player.check_parameters(q)
    with pytest.raises(bagio.BagError, match='not in the bag'):
        bag_player.check_parameters({**q, 'bag': str(REACH), 'topics': ['/elevation/dig']})
    assert bag_player.check_parameters({**q, 'bag': str(REACH), 'rate': 2.0}).message_count == 628
    pb = Playback(REACH, [schema.LIDAR_POINTS], timing='stamp')
    times = [t for t, _ in pb]
    assert len(times) == 8 and times == sorted(times) and pb.types == {schema.LIDAR_POINTS: schema.POINT_CLOUD_TYPE}
