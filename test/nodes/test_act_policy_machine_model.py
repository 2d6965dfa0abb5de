"""act_policy -p machine_model:=fitted.yaml: the node decodes its valve commands for the machine's fitted model
(exact.policy.decoding), the same commands load_policy(machine_model=) gives; a missing file is named."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from rclpy.parameter import Parameter
from test_e2e import tiny_checkpoint

from exact.hydraulics import plant_path
from exact.policy.decoding import machine_decoding
from exact.policy.export import load_policy
from exact_ros.nodes.act_policy import ActPolicy
from rosutil import RosContext


def test_the_node_decodes_for_the_machine_model_and_names_a_missing_one(tmp_path):
    ckpt = tiny_checkpoint(tmp_path / 'tiny.pt')
    fitted = tmp_path / 'fitted.yaml'
    shutil.copy(plant_path('worn'), fitted)  # stands for exact model fit's output
    joints = np.array([0.1, 0.3, -1.2, -0.8])
    frames = {'camera': np.random.default_rng(0).integers(0, 256, (32, 48, 3), dtype=np.uint8)}
    plain = load_policy(str(ckpt)).step(joints, frames).action
    with RosContext() as ros:
        node = ActPolicy(context=ros.context, parameter_overrides=[
            Parameter('checkpoint', value=str(ckpt)), Parameter('machine_model', value=str(fitted))])
        ros.nodes.append(node)
        assert node.get_parameter('machine_model').value == str(fitted)
        action = node.runner.step(joints, frames).action
        assert np.allclose(action, machine_decoding(fitted)(plain[None])[0])
        assert not np.allclose(action, plain)
        with pytest.raises(FileNotFoundError, match='machine_model'):
            ActPolicy(context=ros.context, parameter_overrides=[
                Parameter('checkpoint', value=str(ckpt)), Parameter('machine_model', value=str(tmp_path / 'no.yaml'))])
