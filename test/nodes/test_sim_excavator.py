"""sim_excavator on real DDS (localhost): Eq. 1 stepping in lockstep, CAN valve frames, fitted models, replay.

Each test runs the node in this process (the python-can virtual bus reaches only the same process) with a private
context; its schema topics are remapped under a namespace of the test's own, and every wait is for a message or
a match, never a sleep.
"""

from __future__ import annotations

import uuid

import can
import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CompressedImage, JointState
from std_msgs.msg import Float64

from exact.bridge import ValveCodec
from exact.config import write_yaml
from exact.constants import NEUTRAL
from exact.data import bagio, schema
from exact.hydraulics import load_plant
from exact.hydraulics.base import PAPER_COEFFS
from exact.io.simulated import SimMachineConfig, SimulatedMachine
from exact_msgs.msg import ValveCommand
from exact_ros.convert import joint_positions, joint_state_msg, joint_velocities, valve_msg
from exact_ros.nodes.sim_excavator import PARAMETERS, SimExcavator, check_parameters
from rosutil import ROOT, RosContext, start_node

TIMEOUT = 10.0
REST = np.array([0.0, 0.48, 1.57, 1.51])
V = (NEUTRAL + 3000, NEUTRAL - 4000, NEUTRAL + 2000, NEUTRAL - 1500)
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def eq1_increment(values, coeffs=PAPER_COEFFS) -> np.ndarray:
    """Joint change per 0.1 s step of ExACT Eq. 1 (unit rad per step; exactly 0 at neutral, as the paper says) [rad]."""
    return np.array([0.0 if v == NEUTRAL else coeffs[j][0] * v + coeffs[j][1]
                     for j, v in zip(('swing', 'boom', 'stick', 'bucket'), values)])


class SimRig:
    """A SimExcavator node under its own namespace and a test node subscribed to its outputs (Eq. 1 plant unless
    ``valve_model`` is given: the node's default is the realistic plant)."""

    def __init__(self, **params) -> None:
        params = {'valve_model': 'paper_linear', **params}
        self.ns = f'/sim{uuid.uuid4().hex[:10]}'
        remaps = [a for t in schema.TOPICS for a in ('-r', f'{t}:={self.ns}{t}')]
        self.ros = RosContext()
        self.node = SimExcavator(context=self.ros.context, cli_args=['--ros-args', *remaps],
                                 parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        self.ros.executor.add_node(self.node)
        self.ros.nodes.append(self.node)
        self.test = self.ros.node('sim_test')
        self.joints: list[JointState] = []
        self.camera: list[CompressedImage] = []
        self.test.create_subscription(JointState, self.topic(schema.JOINT_STATES), self.joints.append, RELIABLE)
        self.test.create_subscription(CompressedImage, self.topic(schema.CAMERA_FRONT), self.camera.append, RELIABLE)
        self.payloads: list[Float64] = []
        self.test.create_subscription(Float64, self.topic(schema.PAYLOAD), self.payloads.append, RELIABLE)
        self.valve_pub = self.test.create_publisher(ValveCommand, self.topic(schema.VALVE_CMD), 10)
        self.target_pub = self.test.create_publisher(JointState, self.topic(schema.JOINT_TARGET), 10)

    def topic(self, name: str) -> str:
        return f'{self.ns}{name}'

    def wait(self, predicate, what: str) -> None:
        self.ros.spin_until(predicate, TIMEOUT, what)

    def now(self) -> float:
        return self.test.get_clock().now().nanoseconds * 1e-9

    def lockstep_valves(self, values, steps: int) -> np.ndarray:
        """Send ``steps`` valve commands one at a time; (steps + 1, 4) positions from the initial state on."""
        self.wait(lambda: self.joints, 'the initial joint state')
        self.wait(lambda: self.valve_pub.get_subscription_count() > 0, 'the valve subscription')
        for k in range(steps):
            self.valve_pub.publish(valve_msg(values, self.now()))
            self.wait(lambda k=k: len(self.joints) >= k + 2, f'joint state after step {k + 1}')
        return np.array([joint_positions(m) for m in self.joints])

    def close(self) -> None:
        self.ros.close()


@pytest.fixture()
def make_rig():
    rigs: list[SimRig] = []

    def make(**params) -> SimRig:
        rigs.append(SimRig(**params))
        return rigs[-1]

    yield make
    for r in rigs:
        r.close()


def test_constant_valve_command_follows_eq1_exactly_in_lockstep(make_rig):
    r = make_rig(lockstep=True)
    q = r.lockstep_valves(V, 10)
    assert len(r.joints) == 11  # the initial state + one per command, nothing else
    np.testing.assert_allclose(q[0], REST, atol=0)
    np.testing.assert_allclose(np.diff(q, axis=0), np.tile(eq1_increment(V), (10, 1)), rtol=0, atol=1e-12)
    vel = joint_velocities(r.joints[-1])
    np.testing.assert_allclose(vel, eq1_increment(V) / 0.1, rtol=1e-12)  # [rad/s]
    stamps = [bagio.stamp_seconds(m) for m in r.joints]
    assert np.all(np.diff(stamps) > 0) and r.joints[0].header.frame_id == schema.FRAME_BASE
    assert r.node.machine.step_index == 10
    # the payload beside every joint state (the weighing system's reading; the bucket holds no soil here)
    r.wait(lambda: len(r.payloads) >= 11, 'a payload message per step')
    assert len(r.payloads) == 11 and r.payloads[-1].data == r.node.machine.sim.payload == 0.0


def test_valve_frames_on_a_virtual_can_bus_move_it(make_rig):
    channel = f'sim-can-{uuid.uuid4().hex[:8]}-vbus'
    peer = can.Bus(interface='virtual', channel=channel)
    try:
        r = make_rig(lockstep=True, command_source='can', can_channel=channel)
        codec = ValveCodec()
        r.wait(lambda: r.joints, 'the initial joint state')
        values = [(NEUTRAL + 2000 * (k % 2), NEUTRAL - 1000, NEUTRAL, NEUTRAL + 3000) for k in range(4)]
        for k, v in enumerate(values):
            if k == 2:  # a corrupted frame and foreign frames in between move nothing
                bad = codec.encode_valve((NEUTRAL + 5000,) * 4, 15)
                bad.data[0] ^= 0x01
                peer.send(bad)
                peer.send(codec.encode_rc((NEUTRAL + 5000,) * 4, 0))
            peer.send(codec.encode_valve(v, k))
            r.wait(lambda k=k: len(r.joints) >= k + 2, f'joint state after frame {k}')
        assert len(r.joints) == 5
        q = np.array([joint_positions(m) for m in r.joints])
        np.testing.assert_allclose(np.diff(q, axis=0), [eq1_increment(v) for v in values], rtol=0, atol=1e-12)
        assert dict(r.node._codec.rejected) == {'checksum': 1}
        assert r.node._codec.decoded['rc'] == 1
    finally:
        peer.shutdown()


def test_a_fitted_valve_model_file_is_loaded(make_rig, tmp_path):
    data = load_plant('paper_linear').to_dict()
    data['name'] = 'fitted_on_the_workbench'
    fitted = {j: (1.5 * a, 1.5 * b - 1e-3) for j, (a, b) in PAPER_COEFFS.items()}
    data['base']['joints'] = {j: {'a': a, 'b': b} for j, (a, b) in fitted.items()}
    path = tmp_path / 'fitted.yaml'
    write_yaml(path, data)
    q0 = [0.1, 0.5, 1.5, 1.4]
    r = make_rig(lockstep=True, valve_model=str(path), initial_joints=q0)
    assert r.node.machine.sim.plant.name == 'fitted_on_the_workbench'
    q = r.lockstep_valves(V, 3)
    np.testing.assert_allclose(q[0], q0, atol=0)
    np.testing.assert_allclose(np.diff(q, axis=0), np.tile(eq1_increment(V, fitted), (3, 1)), rtol=0, atol=1e-12)
    assert np.abs(eq1_increment(V, fitted) - eq1_increment(V)).min() > 1e-3  # not the paper's model


def test_replay_mode_publishes_the_bags_camera_frames_in_step(make_rig):
    bag = ROOT / 'bags' / 'reach'
    recorded = bagio.read_bag(bag, [schema.JOINT_STATES, schema.CAMERA_FRONT])
    r = make_rig(lockstep=True, sensors='replay', replay_bag=str(bag), sensor_qos='reliable')
    assert r.node.machine.replay.missing == [schema.ELEVATION_DIG, schema.ELEVATION_DUMP]  # reach has no maps
    r.wait(lambda: r.camera, 'the initial camera frame')
    np.testing.assert_allclose(joint_positions(r.joints[0]), recorded[schema.JOINT_STATES].values[0], atol=0)
    q = r.lockstep_valves((NEUTRAL,) * 4, 5)
    r.wait(lambda: len(r.camera) >= 6, 'six camera frames')
    assert len(r.camera) == 6
    raw = recorded[schema.CAMERA_FRONT].values._msgs  # the recorded CompressedImage messages
    for k, (img, js) in enumerate(zip(r.camera, r.joints)):
        assert bytes(img.data) == bytes(raw[k].data), f'step {k}: not the bag frame {k}'
        assert img.header.stamp == js.header.stamp  # re-stamped with the step
        assert img.format == raw[k].format and img.header.frame_id == schema.FRAME_CAMERA
    np.testing.assert_allclose(q, np.tile(q[0], (6, 1)), atol=0)  # neutral: the sim stands still


def test_joint_targets_are_tracked(make_rig):
    r = make_rig(lockstep=True, command_source='joint_target')
    r.wait(lambda: r.joints, 'the initial joint state')
    r.wait(lambda: r.target_pub.get_subscription_count() > 0, 'the target subscription')
    target = REST + np.array([0.15, -0.1, 0.1, -0.2])
    for k in range(30):
        r.target_pub.publish(joint_state_msg(target, r.now()))
        r.wait(lambda k=k: len(r.joints) >= k + 2, f'joint state after target {k}')
    q = np.array([joint_positions(m) for m in r.joints])
    err = np.abs(q - target)
    assert np.all(err[-1] < 0.25 * err[0]), (err[0], err[-1])
    assert np.all(np.abs(np.diff(err, axis=0)) < 0.1)  # no jumps


def test_real_time_mode_steps_at_10_hz_and_times_out_to_neutral(make_rig):
    r = make_rig(command_timeout_s=0.5)
    r.wait(lambda: r.valve_pub.get_subscription_count() > 0 and r.joints, 'the valve subscription, a joint state')
    r.valve_pub.publish(valve_msg(V, r.now()))
    n0 = len(r.joints)
    r.wait(lambda: len(r.joints) >= n0 + 12, '12 more joint states')
    q = np.array([joint_positions(m) for m in r.joints])
    stamps = np.array([bagio.stamp_seconds(m) for m in r.joints])
    assert 0.07 < np.median(np.diff(stamps)) < 0.2  # the 10 Hz timer (loose: shared CPUs)
    moved = np.abs(np.diff(q, axis=0)).sum(axis=1) > 0
    assert not moved[:n0 - 1].any()  # standing still before the command
    assert 1 <= moved.sum() <= 7  # the command held for <= 0.5 s only (timeout), then neutral
    assert not moved[-3:].any() and r.node.machine.timeouts >= 1


def test_machine_core_holds_and_times_out():
    m = SimulatedMachine(SimMachineConfig(command_timeout_s=0.5))
    np.testing.assert_array_equal(m.valve_command(0.0), [NEUTRAL] * 4)
    m.submit(V, now=10.0)
    np.testing.assert_array_equal(m.valve_command(10.5), V)
    np.testing.assert_array_equal(m.valve_command(10.51), [NEUTRAL] * 4)
    with pytest.raises(ValueError, match='outside'):
        m.submit((20000, NEUTRAL, NEUTRAL, NEUTRAL), 11.0)
    with pytest.raises(ValueError, match='4 finite'):
        m.submit((np.nan, NEUTRAL, NEUTRAL, NEUTRAL), 11.0)
    with pytest.raises(ValueError, match='initial_joints'):
        SimulatedMachine(SimMachineConfig(initial_joints=(0.0, 3.0, 1.5, 1.5)))


def test_bad_parameters_name_the_parameter():
    p = {name: default for name, default, *_ in PARAMETERS}
    assert check_parameters(p) == SimMachineConfig(initial_joints=(), lidar_beams=())
    for change, word in (({'command_source': 'ros1'}, 'command_source'), ({'sensors': 'replay'}, 'replay_bag'),
                         ({'resolution': [4, 4]}, 'resolution'), ({'initial_joints': [0.0]}, 'initial_joints'),
                         ({'jpeg_quality': 0}, 'jpeg_quality'), ({'sensor_qos': 'fast'}, 'sensor_qos')):
        with pytest.raises(ValueError, match=word):
            check_parameters({**p, **change})
    ros = RosContext()
    try:
        with pytest.raises(Exception, match='nonexistent'):
            SimExcavator(context=ros.context, parameter_overrides=[Parameter('valve_model', value='/nonexistent.yaml')])
    finally:
        ros.close()


def test_params_file_lists_every_parameter():
    path = ROOT / 'params' / 'ros' / 'sim_excavator.yaml'
    params = yaml.safe_load(path.read_text())['sim_excavator']['ros__parameters']
    assert set(params) == {name for name, *_ in PARAMETERS}
    assert check_parameters(params) == check_parameters({name: d for name, d, *_ in PARAMETERS})


def test_the_installed_node_exits_with_code_1_naming_a_bad_parameter():
    proc = start_node('exact_ros', 'sim_excavator', '-r', f'__ns:=/simbad{uuid.uuid4().hex[:8]}',
                      '-p', 'sensors:=replay', '-p', 'replay_bag:=/nonexistent/bag')
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 1, out
    assert 'start failed' in out and '/nonexistent/bag' in out
