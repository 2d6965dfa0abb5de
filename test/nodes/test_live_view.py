"""The live view of the demo graph seen by a Foxglove WebSocket client written here from the protocol (subprotocol
foxglove.sdk.v1, what foxglove-sdk 0.30 speaks, the successor of foxglove.websocket.v1 with the same frames:
serverInfo, advertise, subscribe, binary message data), decoding each message with the schema the server
advertised (rosbags, not ExACT's or rclpy's types)."""

from __future__ import annotations

import json
import re
import socket
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from test_e2e import tiny_checkpoint
from websockets.sync.client import connect

from exact.data import schema
from exact.io.liveview import LAYOUT_FILE, ROBOT_DESCRIPTION, check_loopback, layout
from exact.machine import load_excavator
from exact.machine.frames import frame_tree
from exact.machine.params import params_dir
from exact.machine.urdf import urdf_xml
from exact_ros.bringup import Graph, load_graph
from exact_ros.nodes import live_view
from rosutil import ROOT, start_node

SUBPROTOCOL = 'foxglove.sdk.v1'  # what foxglove-sdk 0.30 speaks (successor of foxglove.websocket.v1, same frames)
OP_MESSAGE_DATA = 0x01
WANTED = (schema.CAMERA_FRONT, schema.JOINT_STATES, schema.TF, schema.TF_STATIC, schema.VALVE_CMD,
          ROBOT_DESCRIPTION, '/diagnostics', '/can_bridge/status')


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def decoder(schema_name: str, text: str):
    """A rosbags typestore holding the advertised ros2msg schema (main type + its 'MSG: pkg/Type' sections)."""
    store = get_typestore(Stores.EMPTY)
    sections = re.split(r'^=+\s*$', text, flags=re.M)
    types = {}
    for i, sec in enumerate(sections):
        name = schema_name
        if i:
            head, _, sec = sec.strip().partition('\n')
            pkg, typ = head.removeprefix('MSG: ').strip().split('/')
            name = f'{pkg}/msg/{typ}'
        types.update(get_types_from_msg(sec, name))
    store.register(types)
    return lambda data: store.deserialize_cdr(data, schema_name)


class FoxgloveClient:
    """The client side of the Foxglove WebSocket protocol, enough to subscribe and decode."""

    def __init__(self, port: int, timeout: float) -> None:
        self.ws = None
        t0 = time.monotonic()
        while self.ws is None:  # the server comes up with the node process
            try:
                self.ws = connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL], open_timeout=5).__enter__()
            except OSError:
                if time.monotonic() - t0 > timeout:
                    raise
                time.sleep(0.2)  # retrying a refused connection, not synchronising on data
        assert self.ws.subprotocol == SUBPROTOCOL
        self.channels: dict[int, dict] = {}
        self.subs: dict[int, dict] = {}
        self.info: dict = {}
        self.status: list[str] = []
        self.resent = 0

    def poll(self, timeout: float = 1.0) -> tuple[str, object, int] | None:
        """One server message: ('json', dict, 0) or ('data', decoded message, sub id); None on timeout."""
        try:
            frame = self.ws.recv(timeout=timeout)
        except TimeoutError:
            return None
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg['op'] == 'serverInfo':
                self.info = msg
            elif msg['op'] == 'advertise':
                for ch in msg['channels']:
                    self.channels[ch['id']] = ch
            elif msg['op'] == 'status':
                self.status.append(msg['message'])
                self._resend_unknown(msg['message'])
            return 'json', msg, 0
        op, sub_id, log_time = struct.unpack_from('<BIQ', frame)
        assert op == OP_MESSAGE_DATA and log_time > 0
        return 'data', self.subs[sub_id]['decode'](frame[13:]), sub_id

    def subscribe(self, channel: dict) -> int:
        assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg'
        sub_id = len(self.subs) + 1
        self.subs[sub_id] = {'topic': channel['topic'], 'channel': channel['id'],
                             'decode': decoder(channel['schemaName'], channel['schema'])}
        self._send_subscribe(sub_id, channel['id'])
        return sub_id

    def _send_subscribe(self, sub_id: int, channel_id: int) -> None:
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [{'id': sub_id, 'channelId': channel_id}]}))

    def _resend_unknown(self, text: str) -> None:
        """foxglove-sdk 0.30 can advertise a channel a moment before it accepts subscriptions to it: a subscribe sent
        at once is refused ('Unknown channel ID: N'; seen here once in 13 connections made while channels were being
        added). The channel was advertised, so it is known by now: subscribe again (at most 5 times a channel)."""
        found = re.search(r'Unknown channel ID: (\d+)', text)
        if found:
            for sub_id, sub in self.subs.items():
                if sub['channel'] == int(found.group(1)) and sub.setdefault('resent', 0) < 5:
                    sub['resent'] += 1
                    self.resent += 1
                    self._send_subscribe(sub_id, sub['channel'])

    def close(self) -> None:
        self.ws.__exit__(None, None, None)


def test_a_foxglove_client_receives_and_decodes_the_demo_graph(tmp_path: Path):
    ckpt = tiny_checkpoint(tmp_path / 'tiny.pt')
    overrides = {'machine': {'sim_excavator': {'resolution': [32, 48], 'initial_joints': [0.2, 0.4, 1.4, 0.9]}},
                 'camera': {'height': 32, 'width': 48}, 'policy': {'checkpoint': str(ckpt)}}
    specs = load_graph(ROOT / 'params/graphs/reach_sim.yaml', overrides)
    port = free_port()
    got: dict[str, list] = {t: [] for t in WANTED}
    view = start_node('exact_ros', 'live_view', '-p', f'port:={port}', '-p', 'discovery_period_s:=0.2')
    client = None
    try:
        with Graph(specs, echo=False, log_dir=tmp_path) as graph:
            client = FoxgloveClient(port, timeout=60)
            t0 = time.monotonic()
            while not all(got.values()) or not any(_moving(m) for m in got[schema.VALVE_CMD]):
                assert time.monotonic() - t0 < 180, _waiting_for(got, client, graph)
                assert view.poll() is None, view.communicate()[0][-2000:]
                event = client.poll()
                if event is None:
                    continue
                kind, msg, sub = event
                if kind == 'json' and msg['op'] == 'advertise':
                    for ch in msg['channels']:
                        if ch['topic'] in WANTED:
                            client.subscribe(ch)
                elif kind == 'data':
                    got[client.subs[sub]['topic']].append(msg)
            assert not graph.dead()
            graph.stop()
        info = client.info
        print(f'live view test: {client.resent} subscriptions sent again after the server refused them '
              f'{client.status}')  # shown with pytest -s
    except AssertionError as exc:  # with what the live view logged (its subscriptions, resubscriptions)
        view.terminate()
        raise AssertionError(f'{exc}\nlive_view output: {view.communicate(timeout=30)[0][-3000:]}') from None
    finally:
        if client is not None:
            client.close()
        view.terminate()
        out = '' if view.stdout.closed else view.communicate(timeout=30)[0]  # read already on a failure
    assert view.returncode == 0, out[-2000:]
    assert info['name'] == 'ExACT live view'
    cam = got[schema.CAMERA_FRONT][0]
    assert cam.format == 'jpeg' and bytes(cam.data[:2]) == b'\xff\xd8' and cam.header.frame_id == 'camera_front'
    js = got[schema.JOINT_STATES][0]
    assert list(js.name) == ['swing', 'boom', 'stick', 'bucket'] and np.all(np.isfinite(js.position))
    tf = got[schema.TF][0]
    assert {(t.header.frame_id, t.child_frame_id) for t in tf.transforms} == {
        (p, c) for p, c, _ in frame_tree(load_excavator()).joint_transforms([0, 0, 0, 0])}
    assert {t.child_frame_id for t in got[schema.TF_STATIC][0].transforms} >= {'lidar', 'camera_front', 'base_link'}
    assert got[ROBOT_DESCRIPTION][0].data == urdf_xml(load_excavator())
    assert any(_moving(m) for m in got[schema.VALVE_CMD])  # the policy's commands, not only neutral
    names = {s.name for d in got['/diagnostics'] for s in d.status}
    assert any('valve path' in n for n in names), names  # can_bridge's; the simulator's may come too
    assert got['/can_bridge/status'][0].frames_sent >= 0


def _waiting_for(got: dict, client: FoxgloveClient, graph: Graph) -> str:
    """What the demo-graph test still waits for, named (pytest would truncate a dict of counts)."""
    missing = [t for t, v in got.items() if not v]
    moving = sum(_moving(m) for m in got[schema.VALVE_CMD])
    advertised = sorted(ch['topic'] for ch in client.channels.values())
    subscribed = sorted(s['topic'] for s in client.subs.values())
    last = {s.name: f'{s.message} {[(v.key, v.value) for v in s.values][:8]}'
            for d in got['/diagnostics'][-6:] for s in d.status}  # e.g. the policy's hold reasons and counters
    logs = {p.name: p.read_text()[-600:] for p in sorted(graph.log_dir.glob('*.log'))} if graph.log_dir else {}
    return (f'no message on {missing}; {moving}/{len(got[schema.VALVE_CMD])} valve commands moving; '
            f'server status {client.status[-5:]}; '
            f'advertised {advertised}; subscribed {subscribed}; dead nodes {graph.dead()}; '
            f'last diagnostics {last}; node logs {logs}')


def _moving(m) -> bool:
    return [m.swing, m.boom, m.stick, m.bucket] != [8190] * 4


def test_live_view_binds_only_loopback_and_names_bad_parameters():
    assert check_loopback('127.0.0.1') == '127.0.0.1' and check_loopback('::1') == '::1'
    for host in ('0.0.0.0', '192.168.1.10', 'example.org', ''):
        with pytest.raises(ValueError, match='loopback'):
            check_loopback(host)
    p = {name: default for name, default, _ in live_view.PARAMETERS}
    assert p['host'] == '127.0.0.1'
    with pytest.raises(ValueError, match='parameter host'):
        live_view.check_parameters({**p, 'host': '0.0.0.0'})
    with pytest.raises(ValueError, match='parameter port'):
        live_view.check_parameters({**p, 'port': 0})


def test_the_shipped_layout_is_the_generated_one_and_names_served_topics():
    shipped = json.loads((params_dir() / LAYOUT_FILE).read_text())
    assert shipped == layout(), 'regenerate: python -c "from exact.io.liveview import write_layout; ' \
                                f'write_layout(\'params/{LAYOUT_FILE}\')"'
    text = json.dumps(shipped)
    topics = set(re.findall(r'"(/[a-z_/]+)', text)) | {m.split('.')[0] for m in re.findall(r'"(/[a-z_/.]+)', text)}
    served = {name: default for name, default, _ in live_view.PARAMETERS}['topics']
    used = {t for t in topics if not t.startswith('/lib')}
    assert {schema.CAMERA_FRONT, schema.VALVE_CMD, schema.JOINT_STATES, ROBOT_DESCRIPTION} <= used
    assert used <= set(served), used - set(served)


def test_a_client_connecting_late_still_gets_the_urdf_and_only_subscribed_topics():
    from exact.data.msgdefs import typestore
    from exact.io.liveview import LiveView

    ts = typestore()
    String = ts.types['std_msgs/msg/String']
    view = LiveView(port=free_port())
    client = None
    try:
        view.add_topic(ROBOT_DESCRIPTION, 'std_msgs/msg/String')
        view.add_topic('/chatter', 'std_msgs/msg/String')
        view.log(ROBOT_DESCRIPTION, bytes(ts.serialize_cdr(String(data='<robot name="x"/>'), 'std_msgs/msg/String')),
                 1)
        view.log('/chatter', bytes(ts.serialize_cdr(String(data='before'), 'std_msgs/msg/String')), 2)
        client = FoxgloveClient(view.port, timeout=10)  # connects after both messages were relayed
        got = []
        t0 = time.monotonic()
        while not got:
            assert time.monotonic() - t0 < 20, client.channels
            event = client.poll()
            if event is None:
                continue
            kind, msg, sub = event
            if kind == 'json' and msg['op'] == 'advertise':
                for ch in msg['channels']:
                    if ch['topic'] == ROBOT_DESCRIPTION:
                        client.subscribe(ch)
            elif kind == 'data':
                got.append((client.subs[sub]['topic'], msg.data))
        assert got == [(ROBOT_DESCRIPTION, '<robot name="x"/>')]  # resent to the late subscriber
        assert view.topics == {ROBOT_DESCRIPTION: 'std_msgs/msg/String', '/chatter': 'std_msgs/msg/String'}
        with pytest.raises(ValueError, match='not known'):
            view.add_topic('/x', 'nope_msgs/msg/Nothing')
    finally:
        if client is not None:
            client.close()
        view.close()


def test_a_subscription_no_later_publisher_can_match_is_made_again():
    """The QoS is chosen from the publishers seen first. Here a latched (transient-local) publisher comes first and
    sends nothing; the one that sends comes later and is volatile, which a transient-local subscription cannot
    match. The live view finds its subscription silent after resubscribe_s and makes it again from the publishers
    seen then; the client receives the late publisher's messages."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from rosutil import RosContext

    topic = f'/lv_resub_{free_port()}/chatter'
    port = free_port()
    with RosContext() as ros:
        peer = ros.node('lv_resub_peer')
        peer.create_publisher(String, topic, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
        view = start_node('exact_ros', 'live_view', '-p', f'port:={port}', '-p', 'discovery_period_s:=0.2',
                          '-p', 'resubscribe_s:=1.0', '-p', f"topics:=['{topic}']")
        client = None
        try:
            client = FoxgloveClient(port, timeout=60)
            ros.spin_until(lambda: client.poll(0.05) is not None and any(
                c['topic'] == topic for c in client.channels.values()), 60, 'the latched topic advertised')
            client.subscribe(next(c for c in client.channels.values() if c['topic'] == topic))
            late = peer.create_publisher(String, topic, 10)  # volatile: unmatched by the first subscription
            got = []

            def received() -> bool:
                late.publish(String(data='late'))
                event = client.poll(0.05)
                if event is not None and event[0] == 'data':
                    got.append(event[1].data)
                assert view.poll() is None, view.communicate()[0][-2000:]
                return bool(got)

            ros.spin_until(received, 60, 'the late volatile publisher\'s messages through the live view')
            assert got[0] == 'late'
        finally:
            if client is not None:
                client.close()
            view.terminate()
            out = view.communicate(timeout=30)[0]
    assert view.returncode == 0, out[-2000:]
    assert f'{topic}: nothing relayed 1 s after subscribing' in out, out[-2000:]
