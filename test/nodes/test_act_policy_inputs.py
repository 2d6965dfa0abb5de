"""act_policy never dies on input (issue 12, item 8), over real DDS against the node as its own process.

Each bad input (non-finite, short or unnamed joint states; empty, undecodable, wrongly sized or non-RGB images) is
sent repeatedly in place of the good one while the other inputs stay good; the node must stay alive, publish the
hold action within one control step, report the refusal (``refused_<reason>`` counter and ``refused_inputs`` in
``~/status``, level WARN) and return to the policy's output once good inputs resume. Input ages are set long
(5 s) so that only the refusal, not staleness, can explain the hold. No sleeps: everything spins until a condition.
"""

from __future__ import annotations

import os
import subprocess
import uuid
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
import torch
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter
from sensor_msgs.msg import CompressedImage, Image, JointState
from test_e2e import tiny_checkpoint

from exact.constants import JOINT_NAMES, NEUTRAL
from exact.policy.checkpoint import save_checkpoint
from exact.policy.config import PolicyConfig
from exact.policy.model.act import build_act
from exact.policy.normalize import Normalizer
from exact_msgs.msg import ValveCommand
from exact_ros.convert import compressed_image_msg, from_time, image_msg, to_time
from exact_ros.nodes.act_policy import ActPolicy
from rosutil import RosContext, node_executable

H, W = 32, 48  # the tiny checkpoint's image size
Q = [0.1, 0.2, 1.3, 0.5]
GOOD_RGB = np.random.default_rng(1).integers(0, 255, (H, W, 3), dtype=np.uint8)
HOLD = [NEUTRAL] * 4


def joints(t: float, names=JOINT_NAMES, positions=Q) -> JointState:
    msg = JointState(name=list(names), position=[float(v) for v in positions])
    msg.header.stamp = to_time(t)
    return msg


def raw_image(t: float, shape=(H, W, 3), encoding='rgb8', height=None, width=None) -> Image:
    a = np.zeros(shape, np.uint8)
    msg = Image(height=shape[0] if height is None else height, width=shape[1] if width is None else width,
                encoding=encoding, step=a[0].nbytes if a.size else 0, data=a.tobytes())
    msg.header.stamp = to_time(t)
    return msg


def garbage_compressed(t: float) -> CompressedImage:
    msg = CompressedImage(format='jpeg', data=b'\xff\xd8 this is not a jpeg' * 8)
    msg.header.stamp = to_time(t)
    return msg


def values(m: ValveCommand) -> list[int]:
    return [m.swing, m.boom, m.stick, m.bucket]


def status_dict(s: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in s.values}


class PolicyProcess:
    """act_policy started as its own process in a namespace of its own, fed by a peer node at 20 Hz."""

    def __init__(self, checkpoint, log_path, compressed: bool = False, resize: bool = False) -> None:
        ns = f'/apin{uuid.uuid4().hex[:10]}'
        self.log_path = log_path
        self.log = open(log_path, 'w')  # a file, not a pipe: a long-running node never blocks on its output
        args = [f'checkpoint:={checkpoint}', 'rate_hz:=10.0', 'max_age_joints:=5.0', 'max_age_images:=5.0',
                f'joints_topic:={ns}/joint_states', f'camera_topic:={ns}/camera', f'valve_topic:={ns}/valve_cmd',
                f'chunk_topic:={ns}/action_chunk', f'camera_compressed:={str(compressed).lower()}',
                f'resize_images:={str(resize).lower()}']
        cmd = [str(node_executable('exact_ros', 'act_policy')), '--ros-args', '-r', f'__ns:={ns}']
        for a in args:
            cmd += ['-p', a]
        self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT, env=os.environ.copy())
        self.ros = RosContext()
        peer = self.peer = self.ros.node(f'peer_{ns[5:]}')
        self.js_pub = peer.create_publisher(JointState, f'{ns}/joint_states', 10)
        self.cam_pub = peer.create_publisher(CompressedImage if compressed else Image, f'{ns}/camera', 10)
        self.good = {'joints': joints,
                     'camera': (lambda t: compressed_image_msg(GOOD_RGB, t, 'png')) if compressed else
                     (lambda t: image_msg(GOOD_RGB, t))}
        self.source = dict(self.good)
        self.valves: list[ValveCommand] = []
        self.statuses: list[DiagnosticStatus] = []
        peer.create_subscription(ValveCommand, f'{ns}/valve_cmd', self.valves.append, 100)
        peer.create_subscription(DiagnosticStatus, f'{ns}/act_policy/status', self.statuses.append, 100)
        self.spin_until(lambda: self.js_pub.get_subscription_count() and self.cam_pub.get_subscription_count(),
                        90, 'act_policy to start and subscribe')
        peer.create_timer(0.05, self._feed)

    def now(self) -> float:
        return self.peer.get_clock().now().nanoseconds * 1e-9

    def _feed(self) -> None:
        t = self.now()
        self.js_pub.publish(self.source['joints'](t))
        self.cam_pub.publish(self.source['camera'](t))

    def switch(self, stream: str, factory: Callable[[float], object]) -> float:
        """Feed ``stream`` from ``factory`` from now on, its first message at once; returns that message's stamp."""
        self.source[stream] = factory
        t = self.now()
        (self.js_pub if stream == 'joints' else self.cam_pub).publish(factory(t))
        return t

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        def check():
            if self.proc.poll() is not None:
                raise AssertionError(f'act_policy exited with {self.proc.returncode} waiting for {what}:\n'
                                     f'{self.log_path.read_text()[-3000:]}')
            return predicate()
        self.ros.spin_until(check, timeout, what)

    def outputs_after(self, t: float) -> list[list[int]]:
        return [values(m) for m in self.valves if from_time(m.header.stamp) > t]

    def wait_live(self) -> float:
        """Until the policy's (non-hold) output is published with no input refused; returns the peer time."""
        t = self.now()
        self.spin_until(lambda: any(v != HOLD for v in self.outputs_after(t)), 60, 'the policy output')
        self.spin_until(lambda: self.statuses and status_dict(self.statuses[-1])['refused_inputs'] == '', 10,
                        'a status with no input refused')
        return t

    def close(self) -> None:
        try:
            self.ros.close()
        finally:
            if self.proc.poll() is None:
                self.proc.terminate()
                self.proc.wait(timeout=20)
            self.log.close()


@pytest.fixture(scope='module')
def checkpoint(tmp_path_factory):
    return tiny_checkpoint(tmp_path_factory.mktemp('ckpt') / 'tiny.pt')


@pytest.fixture(scope='module')
def raw_policy(checkpoint, tmp_path_factory):
    p = PolicyProcess(checkpoint, tmp_path_factory.mktemp('raw') / 'act_policy.log')
    yield p
    p.close()


@pytest.fixture(scope='module')
def compressed_policy(checkpoint, tmp_path_factory):
    p = PolicyProcess(checkpoint, tmp_path_factory.mktemp('compressed') / 'act_policy.log', compressed=True,
                      resize=True)
    yield p
    p.close()


@dataclass(frozen=True)
class Case:
    name: str
    harness: str  # fixture
    stream: str  # the input replaced by the bad message
    bad: Callable[[float], object]  # stamp -> the bad message
    reason: str


CASES = [
    Case('nan_position', 'raw_policy', 'joints', lambda t: joints(t, positions=[float('nan'), 0.2, 1.3, 0.5]),
         'joints_non_finite'),
    Case('inf_position', 'raw_policy', 'joints', lambda t: joints(t, positions=[0.1, 0.2, float('inf'), 0.5]),
         'joints_non_finite'),
    Case('three_positions', 'raw_policy', 'joints', lambda t: joints(t, positions=[0.1, 0.2, 1.3]), 'joints_count'),
    Case('reordered_names_no_positions', 'raw_policy', 'joints',
         lambda t: joints(t, names=['boom', 'swing', 'stick', 'bucket'], positions=[]), 'joints_count'),
    Case('empty_name_list', 'raw_policy', 'joints', lambda t: joints(t, names=[]), 'joints_names'),
    Case('image_0x0', 'raw_policy', 'camera', lambda t: raw_image(t, shape=(0, 0, 3)), 'image_empty'),
    Case('image_wrong_size', 'raw_policy', 'camera', lambda t: raw_image(t, shape=(20, 30, 3)), 'image_size'),
    Case('image_rgba', 'raw_policy', 'camera', lambda t: raw_image(t, shape=(H, W, 4), encoding='rgba8'),
         'image_channels'),
    Case('image_mono', 'raw_policy', 'camera', lambda t: raw_image(t, shape=(H, W), encoding='mono8'),
         'image_channels'),
    Case('image_too_few_bytes', 'raw_policy', 'camera', lambda t: raw_image(t, shape=(10, W, 3), height=H),
         'image_undecodable'),
    Case('compressed_undecodable', 'compressed_policy', 'camera', garbage_compressed, 'image_undecodable'),
]


@pytest.mark.parametrize('case', CASES, ids=[c.name for c in CASES])
def test_bad_input_holds_is_counted_and_recovers(case, request):
    p: PolicyProcess = request.getfixturevalue(case.harness)
    p.wait_live()
    key = f'refused_{case.reason}'
    before = int(status_dict(p.statuses[-1])[key])  # published before the first bad message was sent
    n_status = len(p.statuses)
    t_bad = p.switch(case.stream, case.bad)
    # the status that reflects the refusal (published the moment the input turned bad)
    p.spin_until(lambda: any(status_dict(s)['refused_inputs'] == f'{case.stream}:{case.reason}'
                             for s in p.statuses[n_status:]), 20, f'a status reporting {case.reason}')
    status = next(s for s in p.statuses[n_status:]
                  if status_dict(s)['refused_inputs'] == f'{case.stream}:{case.reason}')
    assert int(status_dict(status)[key]) >= before + 1 and status.level == DiagnosticStatus.WARN
    assert case.reason in status.message
    # the hold action at once: at most one policy output (a step already under way) after the bad message
    p.spin_until(lambda: HOLD in p.outputs_after(t_bad), 10, 'the hold action')
    after = p.outputs_after(t_bad)
    held_within = after.index(HOLD)
    assert held_within <= 1, after
    # and for as long as the input is bad
    p.spin_until(lambda: len(p.outputs_after(t_bad)) >= held_within + 4, 10, 'further steps')
    assert all(v == HOLD for v in p.outputs_after(t_bad)[held_within:]), p.outputs_after(t_bad)
    assert p.proc.poll() is None
    # good inputs again: the flag clears and the policy's output returns
    p.switch(case.stream, p.good[case.stream])
    t_good = p.wait_live()
    assert p.proc.poll() is None
    print(f'{case.name}: alive, hold within {held_within} step(s), {key} {status_dict(status)[key]} in the first '
          f'status after it (WARN), {status_dict(p.statuses[-1])[key]} when the policy output returned '
          f'{p.outputs_after(t_good).index(next(v for v in p.outputs_after(t_good) if v != HOLD))} step(s) after '
          'good inputs resumed')


def test_other_size_is_resized_when_allowed(compressed_policy):
    """resize_images:=true: a 20x30 image is resized to the checkpoint's 32x48, not refused."""
    p = compressed_policy
    p.wait_live()
    before = int(status_dict(p.statuses[-1])['refused_image_size'])
    p.source['camera'] = lambda t: compressed_image_msg(GOOD_RGB[:20, :30].copy(), t, 'png')
    try:
        t = p.now()
        p.spin_until(lambda: sum(v != HOLD for v in p.outputs_after(t)) >= 5, 20, 'policy outputs')
        n = len(p.statuses)
        p.spin_until(lambda: len(p.statuses) > n, 5, 'the next status')
        assert status_dict(p.statuses[-1])['refused_image_size'] == str(before)
        assert status_dict(p.statuses[-1])['refused_inputs'] == ''
        assert all(v != HOLD for v in p.outputs_after(t)[1:])
    finally:
        p.source['camera'] = p.good['camera']
    assert p.proc.poll() is None


def joint_checkpoint(path):
    """A tiny untrained joint-target policy (action_mode 'joint'), as test_e2e.tiny_checkpoint for valves."""
    torch.manual_seed(0)
    cfg = PolicyConfig(image_height=H, image_width=W, chunk_size=5, hidden_dim=32, num_heads=4, ff_dim=64,
                       encoder_layers=1, decoder_layers=1, cvae_encoder_layers=1, backbone_base_width=8,
                       norm_groups=4, backbone_blocks=(1, 1, 1, 1), dropout=0.0, action_mode='joint')
    rng = np.random.default_rng(0)
    norm = Normalizer.fit([rng.normal(size=(50, 4))], [np.asarray(Q) + 0.3 * rng.normal(size=(50, 4))])
    save_checkpoint(path, build_act(cfg), norm, extra={'task': 'reach'})
    return path


def test_joint_task_holds_the_last_good_joints_and_survives_inference_errors(tmp_path):
    """Joint task, in a private context: bad joints -> the last good measured joints as the target; an exception
    in inference -> the hold action and ``step_errors``, then the policy again."""
    ckpt = joint_checkpoint(tmp_path / 'joint.pt')
    with RosContext() as ros:
        node = ActPolicy(context=ros.context, parameter_overrides=[
            Parameter('checkpoint', value=str(ckpt)), Parameter('rate_hz', value=20.0),
            Parameter('max_age_images', value=5.0), Parameter('max_age_joints', value=5.0)])
        ros.executor.add_node(node)
        ros.nodes.append(node)
        peer = ros.node('peer')
        js_pub = peer.create_publisher(JointState, '/excavator/joint_states', 10)
        cam_pub = peer.create_publisher(Image, '/camera/front/preprocessed', 10)
        targets, statuses = [], []
        peer.create_subscription(JointState, '/excavator/joint_target', targets.append, 100)
        peer.create_subscription(DiagnosticStatus, '/act_policy/status', statuses.append, 100)
        ros.spin_until(lambda: js_pub.get_subscription_count() and cam_pub.get_subscription_count(), 20,
                       'act_policy to subscribe')
        source = {'joints': joints}

        def now():
            return peer.get_clock().now().nanoseconds * 1e-9

        def feed():
            t = now()
            js_pub.publish(source['joints'](t))
            cam_pub.publish(image_msg(GOOD_RGB, t))

        def after(t):
            return [list(m.position) for m in targets if from_time(m.header.stamp) > t]

        def policy_output(t):
            return any(not np.allclose(q, Q) for q in after(t))

        peer.create_timer(0.05, feed)
        t = now()
        ros.spin_until(lambda: policy_output(t), 20, 'joint targets from the policy')
        # bad joints: hold position = the last good measured joints
        source['joints'] = lambda t: joints(t, positions=[0.1, float('nan'), 1.3, 0.5])
        t_bad = now()
        js_pub.publish(source['joints'](t_bad))  # the first bad message at once, stamped t_bad
        ros.spin_until(lambda: any(np.allclose(q, Q) for q in after(t_bad)), 10, 'the hold position')
        held = [np.allclose(q, Q) for q in after(t_bad)].index(True)
        assert held <= 1 and node.refusals.bad == {'joints': 'joints_non_finite'}
        ros.spin_until(lambda: statuses and status_dict(statuses[-1])['refused_inputs'] == 'joints:joints_non_finite',
                       5, 'the refusal in the status')
        assert int(status_dict(statuses[-1])['refused_joints_non_finite']) >= 1
        source['joints'] = joints
        t = now()
        ros.spin_until(lambda: policy_output(t), 10, 'the policy again')
        # inference raises: hold, counted, the node keeps running
        step = node.runner.step

        def broken(*args, **kwargs):
            raise RuntimeError('simulated inference failure')

        node.runner.step = broken
        t_err = now()
        ros.spin_until(lambda: node.counters['step_errors'] >= 3, 10, 'failing steps')
        assert all(np.allclose(q, Q) for q in after(t_err))
        n = len(statuses)
        ros.spin_until(lambda: len(statuses) > n, 5, 'a status after the failures')
        assert int(status_dict(statuses[-1])['step_errors']) >= 3
        node.runner.step = step
        t = now()
        ros.spin_until(lambda: policy_output(t), 10, 'the policy after the failures')
