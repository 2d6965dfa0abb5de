"""Replace the wheel build machine's Python paths in the ROS wheels' exported CMake files.

The ros-jazzy-* wheels export CMake targets whose include directories name the interpreter of the
machine that built them (/opt/python/cp311-cp311/...). CMake refuses those imported targets
("includes non-existent path") until they point at this interpreter's include directory and at
numpy's include directory. Idempotent: files already fixed are left alone.
"""

import sys
import sysconfig
from pathlib import Path

import numpy

BUILD_PREFIX = '/opt/python/cp311-cp311'


def replacements() -> list[tuple[str, str]]:
    numpy_rel = 'numpy/_core/include' if int(numpy.__version__.split('.')[0]) >= 2 else 'numpy/core/include'
    return [
        (f'{BUILD_PREFIX}/include/python3.11', sysconfig.get_paths()['include']),
        (f'{BUILD_PREFIX}/lib/python3.11/site-packages/{numpy_rel}', numpy.get_include()),
        # a numpy major-version change since the last fix: the other spelling
        (f'{BUILD_PREFIX}/lib/python3.11/site-packages/numpy/core/include', numpy.get_include()),
        (f'{BUILD_PREFIX}/lib/python3.11/site-packages/numpy/_core/include', numpy.get_include()),
    ]


def main(venv: str) -> int:
    share = Path(venv) / 'share'
    if not share.is_dir():
        print(f'[setup] error: {share} does not exist: is {venv} the project virtual environment?', file=sys.stderr)
        return 1
    fixed = 0
    for path in share.glob('*/cmake/*.cmake'):
        text = path.read_text()
        if BUILD_PREFIX not in text:
            continue
        new = text
        for old, repl in replacements():
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new)
            fixed += 1
    if fixed:
        print(f'[setup] fixed build-machine paths in {fixed} CMake files under {share}')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else '.venv'))
