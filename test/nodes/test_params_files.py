"""One source for each node parameter: every params/ros/<node>.yaml value equals the node's declared default.

A node declares its parameters once, in its ``PARAMETERS`` tuple (name, default, description, ...), the defaults
taken from the core's dataclass where the node wraps one. The YAML files are the launch-ready copies of those
declarations; this test compares them value by value (and type by type: a ROS parameter keeps the type of its
declaration, so ``1`` for a double is an error at launch), so a default changed in the code without its file (or
the reverse) fails here. The few values a file deliberately sets otherwise are listed in ``INTENDED``, each with
the reason; the test also fails when such a listed value no longer holds, so the list cannot go stale.
"""

from __future__ import annotations

import importlib

import pytest
import yaml

from rosutil import ROOT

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
