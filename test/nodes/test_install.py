"""Params and graphs from the ament index: the graph file as the one definition, and a plain (copying) install.

The workspace build is ``--symlink-install``, where a node could still reach ``params/`` through the source tree.
The last test builds the packages with a plain ``colcon build`` into a temporary folder, starts ``can_bridge`` from
there with nothing of the checkout on its paths (no ``EXACT_ROOT``, another working directory) and checks that it
loads the installed DBC and safety limits (``share/exact_ros/params``, found through the ament index).
"""

from __future__ import annotations

import ast
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from exact.resources import params_dir
from exact_ros.bringup import executable_path, graph_path, load_graph
from rosutil import ROOT

LAUNCH = ROOT / 'src' / 'exact_ros' / 'launch' / 'reach_sim.launch.py'
VENV = Path(sys.prefix)


def test_a_graph_is_found_by_name_and_its_params_files_in_the_params_folder():
    assert graph_path('reach_sim') == params_dir() / 'graphs' / 'reach_sim.yaml'
    specs = load_graph('reach_sim')
    assert [s.name for s in specs] == ['machine', 'camera', 'policy']
    for spec in specs:
        assert spec.params and all(Path(p).is_file() and Path(p).parent == params_dir() / 'ros' for p in spec.params)
    with pytest.raises(FileNotFoundError, match=r"graph no_such: .*no_such\.yaml not found.*'reach_sim'"):
        graph_path('no_such')


def test_the_launch_node_of_a_process_is_its_bringup_command(tmp_path):
    specs = load_graph('reach_sim', {'policy': {'checkpoint': '/x/best.pt'}})
    for spec in specs:
        node = spec.launch_node()
        assert node['package'] == 'exact_ros' and node['output'] == 'screen' and 'name' not in node
        cmd = spec.command()
        assert cmd == [str(executable_path(node['executable'])), *node['arguments'], '--ros-args',
                       *node['ros_arguments']], spec.name
    machine, _, policy = (s.launch_node() for s in specs)
    assert machine['executable'] == 'container' and machine['arguments'][:2] == [
        '--node', 'exact_ros.nodes.sim_excavator:SimExcavator']
    assert '-p' in policy['ros_arguments'] and 'checkpoint:=/x/best.pt' in policy['ros_arguments']
    assert 'sim_excavator:command_source:=can' in machine['ros_arguments']
    other = tmp_path / 'ros'
    other.mkdir()
    (other / 'act_policy.yaml').write_text((params_dir() / 'ros' / 'act_policy.yaml').read_text())
    spec = next(s for s in load_graph('reach_sim', params=tmp_path) if s.name == 'policy')
    assert spec.params == [str(other / 'act_policy.yaml')]
    with pytest.raises(FileNotFoundError, match='process machine: params file .*sim_excavator.yaml not found'):
        load_graph('reach_sim', params=tmp_path)[0].command()


def test_the_launch_file_builds_its_nodes_from_the_graph_file_with_defaults():
    """ros2 launch is not on PyPI: the file is read, not run. Its Nodes come from ProcessSpec.launch_node only."""
    tree = ast.parse(LAUNCH.read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)]
    nodes = [c for c in calls if c.func.id == 'Node']
    assert len(nodes) == 1 and not nodes[0].args and [k.arg for k in nodes[0].keywords] == [None]
    assert ast.unparse(nodes[0].keywords[0].value) == 'spec.launch_node()'
    assert any(c.func.id == 'load_graph' for c in calls)
    declared = {c.args[0].value: {k.arg for k in c.keywords} for c in calls if c.func.id == 'DeclareLaunchArgument'}
    assert set(declared) == {'checkpoint', 'graph', 'params_dir'}
    assert all('default_value' in kw and 'description' in kw for kw in declared.values()), declared


def _clean_env(tmp: Path) -> dict[str, str]:
    """The environment without anything of the checkout's install or source tree (the venv's libraries stay)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH', 'EXACT_ROOT')
           and not k.startswith('COLCON_')}
    for var in ('PATH', 'LD_LIBRARY_PATH'):
        env[var] = os.pathsep.join(p for p in env.get(var, '').split(os.pathsep)
                                   if p and not p.startswith(str(ROOT / 'install')))
    env['ROS_LOG_DIR'] = str(tmp / 'roslog')
    return env


def _wait_for_line(proc: subprocess.Popen, needle: str, timeout: float) -> tuple[str | None, str]:
    """The first output line holding ``needle`` (None if the process ended or the time ran out) and all output."""
    seen, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.5)
        if not ready:
            continue
        line = proc.stdout.readline()
        if not line:
            break
        seen.append(line)
        if needle in line:
            return line, ''.join(seen)
    return None, ''.join(seen)


def test_a_plain_colcon_install_finds_params_and_dbc_through_the_ament_index(tmp_path):
    env = _clean_env(tmp_path)
    t0 = time.monotonic()
    build = subprocess.run(
        ['bash', '-c', f'source {VENV}/bin/activate && export AMENT_PREFIX_PATH={VENV} && '
                       f'colcon --log-base log build --metas {ROOT}/colcon.meta --build-base build '
                       f'--install-base install --base-paths {ROOT}/exact_msgs {ROOT}/third_party {ROOT}/src '
                       f'--packages-up-to exact_ros --event-handlers console_direct-'],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    print(f'plain colcon build: {time.monotonic() - t0:.1f} s')
    share = tmp_path / 'install' / 'exact_ros' / 'share' / 'exact_ros' / 'params'
    dbc = share / 'can' / 'exact_excavator.dbc'
    assert dbc.is_file() and not dbc.is_symlink()  # a copy: nothing points back into the checkout
    setup = f'source {VENV}/bin/activate && export AMENT_PREFIX_PATH={VENV} && source install/local_setup.bash'
    probe = subprocess.run(
        ['bash', '-c', f'{setup} && python -c "import exact, exact.resources as r, exact.hydraulics as h; '
                       f'print(exact.__file__); print(r.params_dir()); print(h.plant_path(\'realistic\'))"'],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert probe.returncode == 0, probe.stderr[-3000:]
    module, found, plant = probe.stdout.split()
    assert Path(module).is_relative_to(tmp_path / 'install'), module
    assert Path(found) == share and Path(plant) == share / 'plants' / 'realistic.yaml'
    node = subprocess.Popen(
        ['bash', '-c', f'{setup} && exec install/exact_ros/lib/exact_ros/can_bridge --ros-args --params-file '
                       f'{share}/ros/can_bridge.yaml -p can_interface:=virtual'],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line, out = _wait_for_line(node, 'open, DBC', 120)
    finally:
        node.send_signal(signal.SIGINT)
        rest = node.communicate(timeout=30)[0]
    assert line is not None, out + rest
    assert f'DBC {dbc}' in line and str(share / 'can' / 'safety_limits.yaml') in out + rest, line
    assert node.returncode == 0, out + rest
