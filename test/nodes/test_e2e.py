"""End to end over DDS: joints and images in -> ACT policy -> CAN bridge -> valve frame out on the bus;
a sensor dropout -> neutral frames within 200 ms of the last sensor message."""

from __future__ import annotations

import time
import uuid

import can
import numpy as np
import torch
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image, JointState

from exact.bridge.codec import ValveCodec
from exact.bridge.rc import SimulatedRC
from exact.constants import NEUTRAL
from exact.policy.checkpoint import save_checkpoint
from exact.policy.config import PolicyConfig
from exact.policy.model.act import build_act
from exact.policy.normalize import Normalizer
from exact_ros.convert import joint_state_msg, to_time
from exact_ros.nodes.act_policy import ActPolicy
from exact_ros.nodes.can_bridge import SUCCESS, CanBridge
from rosutil import RosContext


def tiny_checkpoint(path):
    torch.manual_seed(0)
    cfg = PolicyConfig(image_height=32, image_width=48, chunk_size=5, hidden_dim=32, num_heads=4, ff_dim=64,
                       encoder_layers=1, decoder_layers=1, cvae_encoder_layers=1, backbone_base_width=8,
                       norm_groups=4, backbone_blocks=(1, 1, 1, 1), dropout=0.0)
    rng = np.random.default_rng(0)
    # actions around neutral +- 1500 counts: inside the bridge's default envelope (+-6000)
    norm = Normalizer.fit([rng.normal(size=(50, 4))], [NEUTRAL + 1500 * rng.normal(size=(50, 4))])
    save_checkpoint(path, build_act(cfg), norm, extra={'task': 'reach'})
    return path


def test_joints_and_images_to_can_frames_and_dropout_to_neutral(tmp_path):
    ckpt = tiny_checkpoint(tmp_path / 'tiny.pt')
    channel = f'e2e_{uuid.uuid4().hex[:8]}'
    codec = ValveCodec()
    peer_bus = can.Bus(interface='virtual', channel=channel, receive_own_messages=False)
    frames = []  # (receive time [s], values)
    try:
        with RosContext() as ros:
            bridge = CanBridge(context=ros.context, parameter_overrides=[
                Parameter('can_interface', value='virtual'), Parameter('can_channel', value=channel),
                Parameter('auto_arm', value=True)])
            policy = ActPolicy(context=ros.context, parameter_overrides=[
                Parameter('checkpoint', value=str(ckpt)), Parameter('rate_hz', value=10.0)])
            for n in (bridge, policy):
                ros.executor.add_node(n)
                ros.nodes.append(n)
            assert bridge.trigger_configure() == SUCCESS and bridge.trigger_activate() == SUCCESS
            peer = ros.node('sensors')
            js_pub = peer.create_publisher(JointState, '/excavator/joint_states', 10)
            cam_pub = peer.create_publisher(Image, '/camera/front/preprocessed', 10)
            ros.spin_until(lambda: js_pub.get_subscription_count() > 0 and cam_pub.get_subscription_count() > 0,
                           20, 'the policy to subscribe')
            img = np.random.default_rng(2).integers(0, 255, (32, 48, 3), dtype=np.uint8)
            last = {'t': 0.0}

            def feed():
                now = peer.get_clock().now().nanoseconds * 1e-9
                js_pub.publish(joint_state_msg([0.1, 0.2, 1.3, 0.5], now))
                msg = Image(height=32, width=48, encoding='rgb8', step=144, data=img.tobytes())
                msg.header.stamp = to_time(now)
                cam_pub.publish(msg)
                last['t'] = now

            def drain():  # RC frames are the peer's own: it does not receive them
                while (f := peer_bus.recv(timeout=0.0)) is not None:
                    d = codec.decode(f)
                    if d is not None and getattr(d, 'kind', None) == 'valve':
                        frames.append((peer.get_clock().now().nanoseconds * 1e-9, list(d.values)))

            rc = SimulatedRC(codec)  # the operator: enable released, then pressed (consent: the bridge arms)
            peer.create_timer(rc.period_s, lambda: (rc.send(peer_bus, time.time()),
                                                    setattr(rc, 'enable', rc.frames_sent >= 10)))
            feeder = peer.create_timer(0.1, feed)
            peer.create_timer(0.005, drain)
            # steady operation: the last 20 frames (200 ms) all carry the policy's commands
            ros.spin_until(lambda: len(frames) > 20 and all(v != [NEUTRAL] * 4 for _, v in frames[-20:]), 30,
                           'a steady stream of non-neutral valve frames from the policy')
            moving = [v for _, v in frames if v != [NEUTRAL] * 4]
            assert all(2190 <= x <= 14190 for v in moving for x in v)  # inside the bridge envelope
            feeder.cancel()  # sensor dropout
            stop = last['t']
            ros.spin_until(lambda: frames and frames[-1][0] > stop + 0.05 and frames[-1][1] == [NEUTRAL] * 4,
                           10, 'neutral frames after the dropout')
            first_neutral = next(t for t, v in frames if t > stop and v == [NEUTRAL] * 4)
            delay = first_neutral - stop
            print(f'sensor dropout -> neutral CAN frame: {1e3 * delay:.0f} ms')
            assert delay < 0.2
            assert policy.counters['stale_steps'] >= 1
    finally:
        peer_bus.shutdown()
