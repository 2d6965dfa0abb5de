"""A demonstration over the remote-control bridge: RC frames on the CAN bus -> can_bridge -> /rc/valve_cmd ->
the simulated excavator moves and renders -> recorder -> a bag that `exact train` reads as it is."""

from __future__ import annotations

import uuid

import can
import numpy as np
from rclpy.parameter import Parameter

from exact.bridge.codec import ValveCodec
from exact.constants import NEUTRAL
from exact.data import bagio, schema
from exact.policy.config import PolicyConfig
from exact.policy.dataset import EpisodeDataset
from exact_ros.nodes.can_bridge import SUCCESS, CanBridge
from exact_ros.nodes.recorder import Recorder
from exact_ros.nodes.sim_excavator import SimExcavator
from rosutil import RosContext


def test_rc_session_to_training_bag(tmp_path):
    channel = f'rc_{uuid.uuid4().hex[:8]}'
    rc_bus = can.Bus(interface='virtual', channel=channel, receive_own_messages=False)  # the RC receiver
    codec = ValveCodec()
    out = tmp_path / 'demo' / 'episode_000'
    sent = []
    try:
        with RosContext() as ros:
            bridge = CanBridge(context=ros.context, parameter_overrides=[
                Parameter('can_interface', value='virtual'), Parameter('can_channel', value=channel)])
            ros.executor.add_node(bridge)
            ros.nodes.append(bridge)
            assert bridge.trigger_configure() == SUCCESS and bridge.trigger_activate() == SUCCESS
            peer = ros.node('rc_operator')
            k = {'n': 0}

            def rc_tick():
                i = k['n']
                values = [NEUTRAL + int(3000 * np.sin(0.05 * i + j)) for j in range(4)]
                rc_bus.send(codec.encode_rc(values, i % 16))
                sent.append(values)
                k['n'] += 1

            peer.create_timer(0.05, rc_tick)  # the RC receiver sends at 20 Hz (DBC), from the start
            ros.spin_until(lambda: k['n'] >= 5, 20, 'the RC receiver to be sending')  # before recording starts
            # on the machine the RC drives the valves directly; here the simulator follows the decoded RC commands
            remap = ['--ros-args', '-r', f'{schema.VALVE_CMD}:={schema.RC_VALVE_CMD}']
            sim = SimExcavator(context=ros.context, cli_args=remap, parameter_overrides=[
                Parameter('valve_model', value='realistic'), Parameter('sensors', value='render'),
                Parameter('resolution', value=[32, 48]), Parameter('lidar_every', value=0),
                Parameter('publish_elevation', value=False), Parameter('lidar_beams', value=[16, 64])])
            rec = Recorder(context=ros.context, parameter_overrides=[Parameter('output', value=str(out))])
            for n in (sim, rec):
                ros.executor.add_node(n)
                ros.nodes.append(n)
            ros.spin_until(lambda: k['n'] >= 90, 60, '90 RC frames')
            rec.close()  # finalise the bag (what Ctrl-C does)
    finally:
        rc_bus.shutdown()
    topics = bagio.bag_topics(out)
    for t in (schema.JOINT_STATES, schema.RC_VALVE_CMD, schema.CAMERA_FRONT):
        assert topics.get(t, ('', 0))[1] > 20, (t, topics)
    assert schema.VALVE_CMD not in topics  # nothing commanded the machine but the operator
    cfg = PolicyConfig(image_height=32, image_width=48, chunk_size=5, hidden_dim=32, num_heads=4, ff_dim=64,
                       encoder_layers=1, decoder_layers=1, cvae_encoder_layers=1, backbone_base_width=8,
                       norm_groups=4, backbone_blocks=(1, 1, 1, 1))
    ds = EpisodeDataset([out], cfg, task='reach', progress=False)  # as `exact train` reads it
    assert len(ds) > 20
    ep = ds.episodes[0]
    assert set(map(tuple, ep.actions.astype(int).tolist())) <= set(map(tuple, sent)) | {(NEUTRAL,) * 4}
    assert np.ptp(ep.joints, axis=0).max() > 0.01  # the machine moved under the operator's commands
