"""act_policy over real DDS: joints and images in -> valve commands and chunks out; stale inputs -> neutral."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image, JointState
from test_e2e import tiny_checkpoint

from exact.constants import NEUTRAL
from exact_msgs.msg import ActionChunk, ValveCommand
from exact_ros.convert import joint_state_msg, to_time
from exact_ros.nodes.act_policy import ActPolicy
from rosutil import RosContext


@pytest.fixture(scope='module')
def checkpoint(tmp_path_factory):
    return tiny_checkpoint(tmp_path_factory.mktemp('ckpt') / 'tiny.pt')


def image_msg(rgb: np.ndarray, t: float) -> Image:
    msg = Image(height=rgb.shape[0], width=rgb.shape[1], encoding='rgb8', step=3 * rgb.shape[1],
                data=rgb.tobytes())
    msg.header.stamp = to_time(t)
    return msg


def test_inputs_to_valve_commands_and_stale_neutral(checkpoint):
    with RosContext() as ros:
        node = ActPolicy(context=ros.context, parameter_overrides=[
            Parameter('checkpoint', value=str(checkpoint)), Parameter('rate_hz', value=20.0),
            Parameter('max_age_images', value=0.3), Parameter('max_age_joints', value=0.3),
            Parameter('resize_images', value=True)])
        ros.executor.add_node(node)
        ros.nodes.append(node)
        peer = ros.node('peer')
        js_pub = peer.create_publisher(JointState, '/excavator/joint_states', 10)
        cam_pub = peer.create_publisher(Image, '/camera/front/preprocessed', 10)
        valves, chunks = [], []
        peer.create_subscription(ValveCommand, '/excavator/valve_cmd',
                                 lambda m: valves.append((peer.get_clock().now().nanoseconds * 1e-9, m)), 10)
        peer.create_subscription(ActionChunk, '/exact/action_chunk', chunks.append, 10)
        ros.spin_until(lambda: js_pub.get_subscription_count() and cam_pub.get_subscription_count(), 20,
                       'act_policy to subscribe')
        rng = np.random.default_rng(1)
        img = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)  # another size: resized (resize_images)

        def feed():
            now = peer.get_clock().now().nanoseconds * 1e-9
            js_pub.publish(joint_state_msg([0.1, 0.2, 1.3, 0.5], now))
            cam_pub.publish(image_msg(img, now))

        # stale before any input: neutral
        ros.spin_until(lambda: len(valves) >= 2, 10, 'neutral commands before inputs')
        assert all([m.swing, m.boom, m.stick, m.bucket] == [NEUTRAL] * 4 for _, m in valves)
        # fresh inputs: the policy's (untrained, so not neutral) commands and chunks
        peer.create_timer(0.05, feed)
        ros.spin_until(lambda: len(chunks) >= 5, 20, 'action chunks')
        assert chunks[-1].chunk_length == 5 and len(chunks[-1].values) == 20
        live = [m for _, m in valves[-3:]]
        assert any([m.swing, m.boom, m.stick, m.bucket] != [NEUTRAL] * 4 for m in live)
        assert all(0 <= v <= 16380 for m in live for v in (m.swing, m.boom, m.stick, m.bucket))
        # sensor dropout: stop feeding -> neutral within max_age + one period
        for t in list(peer.timers):
            t.cancel()
        stop = peer.get_clock().now().nanoseconds * 1e-9
        ros.spin_until(lambda: [valves[-1][1].swing, valves[-1][1].boom, valves[-1][1].stick,
                                valves[-1][1].bucket] == [NEUTRAL] * 4 and valves[-1][0] > stop, 10,
                       'neutral after the dropout')
        first_neutral = next(t for t, m in valves if t > stop and [m.swing, m.boom, m.stick, m.bucket] == [NEUTRAL] * 4)
        assert first_neutral - stop < 0.3 + 0.05 + 0.1  # max age + one period + delivery
        assert node.counters['stale_steps'] > 0 and node.counters['steps'] > 5


def test_several_checkpoints_run_averaged_with_the_execution_asked(checkpoint, tmp_path):
    from pathlib import Path

    import yaml

    from exact.policy.inference import PolicyAverage
    from exact_ros.nodes.act_policy import PARAMETERS

    params = Path(__file__).resolve().parents[2] / 'params' / 'ros' / 'act_policy.yaml'
    assert set(yaml.safe_load(params.read_text())['act_policy']['ros__parameters']) == {n for n, *_ in PARAMETERS}

    other = tiny_checkpoint(tmp_path / 'other.pt')
    with RosContext() as ros:
        node = ActPolicy(context=ros.context, parameter_overrides=[
            Parameter('checkpoint', value=f'{checkpoint}, {other}'), Parameter('execution', value='ensemble:m=-0.2')])
        ros.nodes.append(node)
        assert isinstance(node.runner, PolicyAverage) and len(node.runner.members) == 2
        assert node.runner.ensembler.m == pytest.approx(-0.2) and node.runner.ensembler.mode == 'ensemble'
        node.runner.reset()
        action, _ = node.runner.step(np.array([0.1, 0.2, 1.3, 0.5]), {'camera': np.zeros((32, 48, 3), np.uint8)})
        assert action.shape == (4,) and np.all(np.isfinite(action))
        with pytest.raises(ValueError, match='parameter execution: .*unknown kind'):
            ActPolicy(context=ros.context, parameter_overrides=[
                Parameter('checkpoint', value=str(checkpoint)), Parameter('execution', value='smooth')])


def test_onnxruntime_backend_commands_what_torch_does_and_reports_on_diagnostics(checkpoint):
    from diagnostic_msgs.msg import DiagnosticArray

    from exact.policy.inference import PolicyRunner
    from exact_ros.convert import valve_values

    reference = PolicyRunner.from_checkpoint(checkpoint, autocast='none')
    with RosContext() as ros:
        with pytest.raises(ValueError, match="backend: 'tensorrt'"):
            ActPolicy(context=ros.context, parameter_overrides=[
                Parameter('checkpoint', value=str(checkpoint)), Parameter('backend', value='tensorrt')])
        node = ActPolicy(context=ros.context, parameter_overrides=[
            Parameter('checkpoint', value=str(checkpoint)), Parameter('backend', value='onnxruntime'),
            Parameter('trigger', value='joints'), Parameter('max_age_images', value=5.0),
            Parameter('max_age_joints', value=5.0)])
        ros.executor.add_node(node)
        ros.nodes.append(node)
        assert node.runner.engine.name == 'onnxruntime'
        peer = ros.node('peer')
        js_pub = peer.create_publisher(JointState, '/excavator/joint_states', 10)
        cam_pub = peer.create_publisher(Image, '/camera/front/preprocessed', 10)
        valves, diags = [], []
        peer.create_subscription(ValveCommand, '/excavator/valve_cmd', valves.append, 10)
        peer.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
        ros.spin_until(lambda: js_pub.get_subscription_count() and cam_pub.get_subscription_count(), 20,
                       'act_policy to subscribe')
        img = np.random.default_rng(4).integers(0, 255, (32, 48, 3), dtype=np.uint8)
        joints = [0.1, 0.2, 1.3, 0.5]
        now = peer.get_clock().now().nanoseconds * 1e-9
        cam_pub.publish(image_msg(img, now))
        js_pub.publish(joint_state_msg(joints, now))  # trigger joints: one step once its image is in
        cam_pub.publish(image_msg(img, now))
        ros.spin_until(lambda: any(not np.all(valve_values(m) == NEUTRAL) for m in valves), 20, 'a policy command')
        got = next(valve_values(m) for m in valves if not np.all(valve_values(m) == NEUTRAL))
        reference.reset()
        want = reference.step(np.array(joints), {'camera': img}).action
        np.testing.assert_allclose(got, np.clip(np.round(want), 0, 16380), atol=1.0)
        ros.spin_until(lambda: any(s.hardware_id == 'act_policy' for d in diags for s in d.status), 10,
                       'act_policy on /diagnostics')
        status = next(s for d in diags for s in d.status if s.hardware_id == 'act_policy')
        assert {kv.key: kv.value for kv in status.values}['backend'] == 'onnxruntime, none'
