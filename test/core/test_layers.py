"""The architecture as a check: imports flow one way through the core's layers, and functions stay readable.

Layers of ``src/exact/exact`` (a module may import its own layer and those below, never above):

    cli, __main__                       command lines
    policy                              ACT model, execution, training, evaluation
    io, workbench                       node cores (recording, replay, sensors) / model workbench
    sim                                 the virtual excavator loop, episode generation
    operators                           scripted demonstrators, tasks
    world, control                      terrain, sensors / valve map, guards, input checks
    machine, data, bridge, hydraulics   kinematics / bag I/O / CAN safety / valve models
    constants, config, __init__         shared constants, the configuration style

Nothing in the core imports rclpy or the ROS message packages (test_core_imports.py); ``exact_ros`` imports the core,
never the other way.
"""

from __future__ import annotations

import ast
from pathlib import Path

CORE = Path(__file__).resolve().parents[2] / 'src' / 'exact' / 'exact'
LAYERS: dict[str, int] = {
    'constants': 0, 'config': 0, '__init__': 0, 'jsonutil': 0, 'resources': 0,
    'machine': 1, 'data': 1, 'bridge': 1, 'hydraulics': 1,
    'world': 2, 'control': 2,
    'operators': 3,
    'sim': 4,
    'io': 5, 'workbench': 5,
    'policy': 6,
    'cli': 7, '__main__': 7,
}
#: Longest function allowed in the core [lines] (issue 17: "functions stay short enough to read at once").
MAX_FUNCTION_LINES = 120
#: Functions allowed to stay longer, each with its reason (keep this list short).
LONG_FUNCTIONS: dict[str, str] = {}


def _unit(path: Path) -> str:
    rel = path.relative_to(CORE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _imports(tree: ast.AST) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
    return out


def test_every_core_unit_has_a_layer():
    units = {_unit(p) for p in CORE.rglob('*.py')}
    missing = sorted(units - set(LAYERS))
    assert not missing, f'give these core packages/modules a layer in test/core/test_layers.py: {missing}'


def test_imports_flow_down_the_layers():
    wrong = []
    for path in sorted(CORE.rglob('*.py')):
        me = _unit(path)
        tree = ast.parse(path.read_text(), str(path))
        for line, module in _imports(tree):
            parts = module.split('.')
            if parts[0] != 'exact' or len(parts) < 2:
                continue
            other = parts[1]
            if other in LAYERS and other != me and LAYERS[other] > LAYERS.get(me, -1):
                wrong.append(f'{path.relative_to(CORE)}:{line} ({me}, layer {LAYERS.get(me)}) imports {module} '
                             f'(layer {LAYERS[other]})')
    assert not wrong, 'imports against the layering:\n' + '\n'.join(wrong)


def test_the_layer_check_sees_a_wrong_import(tmp_path):
    tree = ast.parse('from exact.policy.model.act import build_act\nimport exact.sim.excavator\n')
    found = [m for _, m in _imports(tree)]
    assert found == ['exact.policy.model.act', 'exact.sim.excavator']
    assert LAYERS['policy'] > LAYERS['bridge']  # so a bridge module importing exact.policy would be listed


def _functions(tree: ast.AST, prefix: str = ''):
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield f'{prefix}{node.name}', node.end_lineno - node.lineno + 1
            yield from _functions(node, f'{prefix}{node.name}.')
        elif isinstance(node, ast.ClassDef):
            yield from _functions(node, f'{prefix}{node.name}.')


def test_functions_stay_short():
    long = {}
    for path in sorted(CORE.rglob('*.py')):
        for name, n in _functions(ast.parse(path.read_text(), str(path))):
            if n > MAX_FUNCTION_LINES:
                long[f'{path.relative_to(CORE).as_posix()}:{name}'] = n
    unexpected = {k: v for k, v in long.items() if k not in LONG_FUNCTIONS}
    assert not unexpected, f'functions over {MAX_FUNCTION_LINES} lines (cut them, or allow-list with a reason): ' \
                           f'{unexpected}'
    stale = sorted(set(LONG_FUNCTIONS) - set(long))
    assert not stale, f'allow-listed functions that are short now (remove them from LONG_FUNCTIONS): {stale}'
