"""The core library is importable and usable without ROS: importing all of it never loads rclpy."""

import pkgutil
import subprocess
import sys

import exact

CHECK = r'''
import importlib, pkgutil, sys
import exact
names = ['exact'] + [m.name for m in pkgutil.walk_packages(exact.__path__, 'exact.') if not m.name.endswith('__main__')]
for name in names:
    importlib.import_module(name)
ros = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'exact_msgs', 'sensor_msgs',
                                                          'std_msgs', 'exact_ros'))
print(len(names), ros)
assert not ros, f'core imported ROS modules: {ros}'
'''


def test_core_imports_no_ros():
    out = subprocess.run([sys.executable, '-c', CHECK], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    n_modules = int(out.stdout.split()[0])
    # every module of the core was imported
    modules = [m for m in pkgutil.walk_packages(exact.__path__, 'exact.') if not m.name.endswith('__main__')]
    assert n_modules == 1 + len(modules)
    assert n_modules >= 5


def test_core_constants():
    assert exact.JOINT_NAMES == ('swing', 'boom', 'stick', 'bucket')
    assert exact.NEUTRAL == 8190 and exact.VALVE_MAX == 2 * exact.NEUTRAL
