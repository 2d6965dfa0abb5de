"""One source for each node parameter: every params/ros/<node>.yaml value equals the node's declared default.

A node declares its parameters once, in its ``PARAMETERS`` tuple (name, default, description, ...), the defaults
taken from the core's dataclass where the node wraps one. The YAML files are the launch-ready copies of those
declarations; this test compares them value by value (and type by type: a ROS parameter keeps the type of its
declaration, so ``1`` for a double is an error at launch), so a default changed in the code without its file (or
the reverse) fails here. The few values a file deliberately sets otherwise are listed in ``INTENDED``, each with
the reason; the test also fails when such a listed value no longer holds, so the list cannot go stale.

The last test starts every node as its own process with its own file (``--params-file params/ros/<node>.yaml``, what
each file's header says to run) and reads back over the ROS graph (``~/get_parameters``) the value every listed
parameter holds in the running node.
"""

from __future__ import annotations

import importlib
import signal
import subprocess

import pytest
import yaml
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import parameter_value_to_python
from test_e2e import tiny_checkpoint

from exact.resources import params_dir
from rosutil import ROOT, RosContext, start_node

PARAMS = ROOT / 'params' / 'ros'
FILES = sorted(p.stem for p in PARAMS.glob('*.yaml'))
#: (node, parameter) -> (value in the file, why the file differs from the declared default).
INTENDED: dict[tuple[str, str], tuple[object, str]] = {
    ('can_bridge', 'can_interface'): (
        'socketcan', 'the file is for the excavator (the real bus); the default is the virtual bus of tests and '
                     'off-machine runs, which a wrong launch cannot drive a machine with'),
}


def _declared(node: str) -> dict[str, object]:
    module = importlib.import_module(f'exact_ros.nodes.{node}')
    return {name: default for name, default, *_ in module.PARAMETERS}


def _file(node: str) -> dict[str, object]:
    data = yaml.safe_load((PARAMS / f'{node}.yaml').read_text())
    assert list(data) == [node], f'{node}.yaml: one top-level key, the node name'
    return data[node]['ros__parameters']


def _same(a: object, b: object) -> bool:
    """Equal values of the same ROS type (bool, int, float, str, or a list of one of them)."""
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def test_there_are_params_files_and_each_belongs_to_a_node():
    assert len(FILES) >= 7, FILES
    for node in FILES:
        assert (ROOT / 'src' / 'exact_ros' / 'exact_ros' / 'nodes' / f'{node}.py').is_file(), node


@pytest.mark.parametrize('node', FILES)
def test_params_file_lists_every_parameter_with_its_declared_default(node):
    declared, listed = _declared(node), _file(node)
    assert list(listed) == list(declared), f'{node}.yaml: the parameters of PARAMETERS, in their order'
    wrong = {}
    for name, default in declared.items():
        intended = INTENDED.get((node, name))
        if intended is not None:
            if not _same(listed[name], intended[0]):
                wrong[name] = f'{listed[name]!r} in the file, INTENDED says {intended[0]!r}'
            elif _same(listed[name], default):
                wrong[name] = f'{listed[name]!r} is the default now: remove it from INTENDED'
        elif not _same(listed[name], default):
            wrong[name] = f'{listed[name]!r} in the file, {default!r} declared'
    assert not wrong, f'{node}.yaml differs from the declarations: {wrong}'


def test_intended_differences_name_real_files_and_parameters():
    for node, name in INTENDED:
        assert node in FILES and name in _declared(node), (node, name)


def test_the_comparison_sees_a_changed_value_and_a_changed_type():
    assert _same([1.0, 2], [1.0, 2]) and _same([], [])
    assert not _same(1, 1.0) and not _same(True, 1) and not _same([0.0, 1.0], [0.0, 1]) and not _same('1', 1)


def _required(node: str, tmp_path) -> dict[str, object]:
    """What a node needs beyond its file to come up and stay up here: its required inputs, the virtual bus."""
    return {
        'act_policy': {'checkpoint': str(tiny_checkpoint(tmp_path / 'tiny.pt'))},
        'bag_player': {'bag': str(ROOT / 'bags' / 'reach'), 'wait_for_subscribers': 1, 'wait_timeout_s': 600.0},
        'can_bridge': {'can_interface': 'virtual'},  # the file's socketcan is the machine's bus (INTENDED)
        'recorder': {'output': str(tmp_path / 'recorded')},
    }.get(node, {})


def _get_parameters(ros: RosContext, node: str, proc: subprocess.Popen, names: list[str]) -> dict[str, object]:
    """The values ``names`` hold in the running ``node`` (its ~/get_parameters service); fails if it exits."""
    client = ros.node(f'probe_{node}').create_client(GetParameters, f'/{node}/get_parameters')
    ros.spin_until(lambda: client.service_is_ready() or proc.poll() is not None, 120, f'/{node}/get_parameters')
    # a request sent the moment the service is discovered can lose its response (the server has not matched the
    # client's reply reader yet: a DDS service race seen once in a full suite): ask again every 5 s, for 60 s
    for attempt in range(12):
        future = client.call_async(GetParameters.Request(names=names))
        try:
            ros.spin_until(lambda f=future: f.done() or proc.poll() is not None, 5, f"/{node}/get_parameters answer")
            break
        except AssertionError:
            if attempt == 11:
                raise
    if proc.poll() is not None:
        raise AssertionError(f'{node} exited with {proc.returncode}:\n{proc.communicate()[0][-3000:]}')
    return dict(zip(names, (parameter_value_to_python(v) for v in future.result().values)))


def _stop(procs: dict[str, subprocess.Popen]) -> dict[str, str]:
    out = {}
    for proc in procs.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    for node, proc in procs.items():
        try:
            out[node] = proc.communicate(timeout=30)[0]
        except subprocess.TimeoutExpired:
            proc.kill()
            out[node] = proc.communicate()[0]
    return out


def test_every_node_starts_with_its_own_params_file_and_holds_its_values(tmp_path):
    assert params_dir() / 'ros' == PARAMS
    procs, wrong = {}, {}
    try:
        for node in FILES:
            extra = [a for k, v in _required(node, tmp_path).items() for a in ('-p', f'{k}:={v}')]
            procs[node] = start_node('exact_ros', node, '--params-file', str(PARAMS / f'{node}.yaml'), *extra)
        with RosContext() as ros:
            for node in FILES:
                listed = {**_file(node), **_required(node, tmp_path)}
                held = _get_parameters(ros, node, procs[node], list(listed))
                for name, value in listed.items():
                    # rcl's YAML parser cannot type an empty list: the node gets it NOT_SET (None) and reads
                    # it as its declared [] default
                    if not (_same(held[name], value) or (value == [] and held[name] is None)):
                        wrong[f'{node}.{name}'] = f'{held[name]!r} held, {value!r} in the file'
    finally:
        logs = _stop(procs)
    assert not wrong, wrong
    for node in FILES:
        assert 'Traceback' not in logs[node], f'{node}:\n{logs[node][-3000:]}'
