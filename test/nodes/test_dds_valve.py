"""ValveCommand over real DDS (Fast DDS, localhost only) between separate processes."""

from __future__ import annotations

import signal

import numpy as np

from exact.constants import NEUTRAL
from exact_msgs.msg import ValveCommand
from rosutil import RosContext, start_node


def test_valve_command_from_another_process():
    proc = start_node('exact_ros', 'valve_talker', '-p', 'rate:=20.0', '-p', 'amplitude:=1500')
    got: list[ValveCommand] = []
    try:
        with RosContext() as ros:
            node = ros.node('test_listener')
            node.create_subscription(ValveCommand, '/excavator/valve_cmd', got.append, 10)
            ros.spin_until(lambda: node.count_publishers('/excavator/valve_cmd') > 0, 20, 'the talker to appear')
            ros.spin_until(lambda: len(got) >= 10, 20, '10 ValveCommand messages')
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
    vals = np.array([[m.swing, m.boom, m.stick, m.bucket] for m in got], dtype=float)
    assert np.all(np.abs(vals - NEUTRAL) <= 1500)
    assert vals.std(axis=0).min() > 0  # the sweep moves every valve
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in got])
    assert np.all(np.diff(stamps) > 0)
    # SIGTERM ends the node cleanly (ExternalShutdownException caught in main)
    assert proc.returncode == 0, out


def test_listener_process_receives_from_test_publisher():
    proc = start_node('exact_ros', 'valve_listener', '-p', 'count:=5')
    try:
        with RosContext() as ros:
            node = ros.node('test_talker')
            pub = node.create_publisher(ValveCommand, '/excavator/valve_cmd', 10)
            ros.spin_until(lambda: pub.get_subscription_count() > 0, 20, 'the listener to match')
            for k in range(5):
                msg = ValveCommand()
                msg.swing, msg.boom, msg.stick, msg.bucket = 8190 + k, 100, 16380, 0
                msg.header.stamp = node.get_clock().now().to_msg()
                pub.publish(msg)
            out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, out
    assert 'received 5 ValveCommand messages over DDS' in out
    assert 'swing 8194 boom 100 stick 16380 bucket 0' in out
