"""A demonstration over the remote-control bridge: RC frames on the CAN bus -> can_bridge -> /rc/valve_cmd ->
the simulated excavator moves and renders -> recorder -> a bag that `exact train` reads as it is."""

from __future__ import annotations

import uuid

import numpy as np
from rclpy.parameter import Parameter

from exact.constants import NEUTRAL
from exact.data import bagio, schema
from exact.policy.config import PolicyConfig
from exact.policy.training.dataset import EpisodeDataset
from exact_msgs.msg import ValveCommand
from exact_ros.convert import valve_msg
from exact_ros.nodes.can_bridge import SUCCESS, CanBridge
from exact_ros.nodes.recorder import Recorder
from exact_ros.nodes.sim_excavator import SimExcavator
from rosutil import RosContext


def test_rc_session_to_training_bag(tmp_path):
    """The operator drives the simulated excavator over the RC: ~/rc_levers -> the simulator's RC frames -> can_bridge
    (disarmed: the operator's fresh command is forwarded as its ValveCommand frames) -> the simulator's valves; the
    bridge republishes the RC commands on /rc/valve_cmd and the recorder writes the bag."""
    channel = f'rc_{uuid.uuid4().hex[:8]}'
    out = tmp_path / 'demo' / 'episode_000'
    sent = []
    with RosContext() as ros:
        bridge = CanBridge(context=ros.context, parameter_overrides=[
            Parameter('can_interface', value='virtual'), Parameter('can_channel', value=channel)])
        sim = SimExcavator(context=ros.context, parameter_overrides=[
            Parameter('valve_model', value='realistic'), Parameter('sensors', value='render'),
            Parameter('command_source', value='can'), Parameter('can_channel', value=channel),
            Parameter('rc_mode', value='hold'),  # manual driving: the enable is never pressed, nothing arms
            Parameter('resolution', value=[32, 48]), Parameter('lidar_every', value=0),
            Parameter('publish_elevation', value=False), Parameter('lidar_beams', value=[16, 64])])
        for n in (bridge, sim):
            ros.executor.add_node(n)
            ros.nodes.append(n)
        assert bridge.trigger_configure() == SUCCESS and bridge.trigger_activate() == SUCCESS
        operator = ros.node('rc_operator')
        levers = operator.create_publisher(ValveCommand, '/sim_excavator/rc_levers', 10)
        k = {'n': 0}

        def move_levers():
            i = k['n']
            values = [NEUTRAL + int(3000 * np.sin(0.05 * i + j)) for j in range(4)]
            levers.publish(valve_msg(values, 0.0))
            sent.append(values)
            k['n'] += 1

        ros.spin_until(lambda: levers.get_subscription_count() > 0, 20, 'the simulated RC to listen')
        operator.create_timer(0.05, move_levers)  # the operator's hands at 20 Hz
        ros.spin_until(lambda: bridge.bridge.rc_frames_decoded >= 5, 20, 'RC frames at the bridge')
        rec = Recorder(context=ros.context, parameter_overrides=[Parameter('output', value=str(out))])
        ros.executor.add_node(rec)
        ros.nodes.append(rec)
        ros.spin_until(lambda: k['n'] >= 90, 60, '90 lever positions')
        rec.close()  # finalise the bag (what Ctrl-C does)
        st = bridge.bridge.status(0.0)
        assert st.state == 0 and st.rc is not None and bridge.bridge.safety.counters.operator_ticks > 100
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
