"""The whole reach graph brought up as processes (exact_ros.bringup), talking over DDS and the virtual CAN bus."""

from __future__ import annotations

from pathlib import Path

from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image, JointState
from test_e2e import tiny_checkpoint

from exact_msgs.msg import BridgeStatus, ValveCommand
from exact_ros.bringup import Graph, load_graph
from rosutil import ROOT, RosContext


def test_reach_graph_comes_up_and_closes_the_loop(tmp_path: Path):
    ckpt = tiny_checkpoint(tmp_path / 'tiny.pt')
    overrides = {'machine': {'sim_excavator': {'resolution': [32, 48], 'initial_joints': [0.2, 0.4, 1.4, 0.9]}},
                 'camera': {'height': 32, 'width': 48},
                 'policy': {'checkpoint': str(ckpt)}}
    specs = load_graph(ROOT / 'params/graphs/reach_sim.yaml', overrides)
    assert [s.name for s in specs] == ['machine', 'camera', 'policy']
    joints, images, commands, status = [], [], [], []
    with Graph(specs, echo=False, log_dir=tmp_path) as graph, RosContext() as ros:
        node = ros.node('watcher')
        node.create_subscription(JointState, '/excavator/joint_states', joints.append, qos_profile_sensor_data)
        node.create_subscription(Image, '/camera/front/preprocessed', images.append, qos_profile_sensor_data)
        node.create_subscription(ValveCommand, '/excavator/valve_cmd', commands.append, 10)
        node.create_subscription(BridgeStatus, '/can_bridge/status', status.append, 10)

        def moving():
            return any([m.swing, m.boom, m.stick, m.bucket] != [8190] * 4 for m in commands[-5:])

        ros.spin_until(lambda: moving() and len(images) > 3 and not graph.dead(), 120,
                       'policy commands while the graph runs')
        ros.spin_until(lambda: status and status[-1].frames_sent > 0 and status[-1].commands_received > 0, 30,
                       'the CAN bridge to send frames')
        assert not graph.dead(), {n: list(graph.output[n])[-5:] for n in graph.dead()}
        assert images[-1].height == 32 and images[-1].width == 48
        # armed through the simulated RC's enable press; on a loaded machine a late policy step may put it in
        # watchdog neutral for a moment (the safety behaviour), a stalled RC disarm it until the simulated operator
        # presses again - never e-stop or fault
        ros.spin_until(lambda: any(m.state == BridgeStatus.STATE_ARMED and m.rc_enable for m in status), 30,
                       'the bridge armed through the RC enable')
        assert all(m.state in (BridgeStatus.STATE_ARMED, BridgeStatus.STATE_WATCHDOG_NEUTRAL,
                               BridgeStatus.STATE_DISARMED) for m in status), {m.state for m in status}
        # the simulator moves under the commands that came back over the CAN bus
        n0 = len(joints)
        ros.spin_until(lambda: len(joints) > n0 + 10, 30, 'more joint states')
        assert joints[-1].position.tolist() != joints[n0].position.tolist()
        codes = graph.stop()
    # a process that did not exit 0 shows its last log lines (CI once saw act_policy exit 1 on SIGINT: a race of
    # rclpy's shutdown, test_node_main.py)
    assert all(rc == 0 for rc in codes.values()), {n: (rc, list(graph.output[n])[-20:]) for n, rc in codes.items()
                                                   if rc != 0}
    assert (tmp_path / 'machine.log').read_text().count('final neutral frame sent') >= 1
