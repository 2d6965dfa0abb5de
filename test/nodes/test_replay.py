"""Replay: a bag from bags/ played through the policy against sim_excavator (lockstep, replayed camera, Eq. 1)
gives the trajectory of `exact eval`'s offline protocol, within TOLERANCE: the ROS path rounds valve commands to
whole counts and the offline protocol does not, so each step may differ by half a count times Eq. 1's largest gain
(bucket, 5.8151e-6 rad per count per step), which adds up over the steps."""

from __future__ import annotations

import numpy as np
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from test_e2e import tiny_checkpoint

from exact.data import bagio, schema
from exact.hydraulics import load_plant
from exact.machine.params import load_excavator
from exact.policy.eval.protocols import offline_protocol
from exact.policy.inference import PolicyRunner
from exact_ros.convert import joint_positions
from exact_ros.nodes.act_policy import ActPolicy
from exact_ros.nodes.sim_excavator import SimExcavator
from rosutil import ROOT, RosContext

BAG = ROOT / 'bags' / 'reach'
STEPS = 60
TOLERANCE = 0.5 * 5.8151e-6 * STEPS  # [rad] = 1.7e-4 for 60 steps


def test_bag_through_policy_and_sim_matches_offline_protocol(tmp_path):
    ckpt = tiny_checkpoint(tmp_path / 'tiny.pt')
    joints = []
    with RosContext() as ros:
        sim = SimExcavator(context=ros.context, parameter_overrides=[
            Parameter('lockstep', value=True), Parameter('sensors', value='replay'),
            Parameter('replay_bag', value=str(BAG)), Parameter('replay_topics', value=[schema.CAMERA_FRONT]),
            Parameter('valve_model', value='paper_linear'), Parameter('sensor_qos', value='reliable'),
            Parameter('wait_for_subscribers', value=2)])
        policy = ActPolicy(context=ros.context, parameter_overrides=[
            Parameter('checkpoint', value=str(ckpt)), Parameter('trigger', value='joints'),
            Parameter('camera_topic', value=schema.CAMERA_FRONT), Parameter('camera_compressed', value=True),
            Parameter('max_age_joints', value=10.0), Parameter('max_age_images', value=10.0),
            Parameter('resize_images', value=True)])  # the bag's camera images: resized to the checkpoint's
        for n in (policy, sim):
            ros.executor.add_node(n)
            ros.nodes.append(n)
        watcher = ros.node('watcher')
        # a history deeper than the run: on a busy machine a depth of 10 lost states before the watcher read them
        watcher.create_subscription(JointState, schema.JOINT_STATES, lambda m: joints.append(joint_positions(m)),
                                    4 * STEPS)
        ros.spin_until(lambda: len(joints) >= STEPS, 60, f'{STEPS} lockstep joint states')
        assert policy.counters['stale_steps'] == 0 and sim.rejected == 0
    q_ros = np.asarray(joints[:STEPS])

    ep = bagio.load_episode(BAG)
    images = np.stack([ep.images['camera'][t] for t in range(STEPS)])[:, None]  # (T, 1, H, W, 3)
    runner = PolicyRunner.from_checkpoint(ckpt, resize=True)
    offline = offline_protocol(runner, ep.joints[:STEPS], ep.valve[:STEPS], images, ('camera',), 'valve',
                               load_plant('paper_linear'), load_excavator())
    q_off = offline.joints
    err = np.abs(q_ros - q_off).max()
    print(f'replay through ROS vs offline protocol: max joint difference {err:.2e} rad over {STEPS} steps, '
          f'motion {np.ptp(q_off, axis=0).max():.3f} rad')
    assert np.ptp(q_off, axis=0).max() > 10 * TOLERANCE  # the policy really moved the machine
    assert err < TOLERANCE
