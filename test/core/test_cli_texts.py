"""What the command lines tell a user: every option of exact generate explained with its default, no RST markup in
the descriptions, exact train's usage naming --config or --resume, and generate.json without machine paths."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from exact import cli
from exact.sim.generate import _relative

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize('command', sorted(cli.COMMANDS))
def test_descriptions_have_no_rst_markup(command):
    parser = cli.build_parser(command)
    sub = next(a for a in parser._actions if a.dest == 'command').choices[command]
    assert sub.description and '``' not in sub.description, sub.description


def test_generate_help_explains_task_seed_and_the_resolution_default(capsys):
    with pytest.raises(SystemExit):
        cli.main(['generate', '--help'])
    text = ' '.join(capsys.readouterr().out.split())
    assert 'what the scripted operator demonstrates' in text and 'seed of the episodes' in text
    assert 'default 480x640' in text


def test_train_usage_says_config_or_resume(capsys):
    with pytest.raises(SystemExit):
        cli.main(['train', '--help'])
    assert '(--config FILE | --resume CKPT)' in capsys.readouterr().out


def test_generate_json_records_bags_relative_to_itself(tmp_path):
    assert _relative(tmp_path / 'out' / 'episode_000', tmp_path / 'out') == 'episode_000'
    for name in ('reach', 'dig_dump', 'dig_dump_return'):
        meta = json.loads((ROOT / 'bags' / f'{name}.generate.json').read_text())
        for e in meta['episodes']:
            assert (ROOT / 'bags' / e['bag']).is_dir(), e['bag']


_BLAS_THREADS = '''
import ctypes, glob, os, sys
from exact import cli
if sys.argv[1] == 'main':
    # fails (no file); --render-resolution's type imports numpy while the arguments are parsed
    cli.main(['eval', '--checkpoint', 'missing.pt', '--data', 'missing', '--render-resolution', '96x128',
              '--threads', '1'])
import numpy
libs = glob.glob(os.path.join(os.path.dirname(numpy.__file__) + '.libs', 'libscipy_openblas64*'))
if not libs:
    print('no-openblas')
    raise SystemExit
print(os.environ.get('OPENBLAS_NUM_THREADS'), ctypes.CDLL(libs[0]).scipy_openblas_get_num_threads64_())
'''


def _blas_threads(mode: str, **env: str) -> str:
    import os
    import subprocess
    import sys

    clean = {k: v for k, v in os.environ.items() if k not in cli.BLAS_THREAD_VARIABLES}
    res = subprocess.run([sys.executable, '-c', _BLAS_THREADS, mode], capture_output=True, text=True,
                         env={**clean, **env}, timeout=300)
    assert res.returncode == 0, res.stderr
    out = res.stdout.strip().splitlines()[-1]
    if out == 'no-openblas':
        pytest.skip("this numpy's wheel does not bundle scipy-openblas")
    return out


def test_threads_option_holds_for_numpys_blas_pool_too():
    """--threads 1 (campaign processes on shared cores) keeps OpenBLAS from spinning one thread per core; a variable
    the user set wins; without the option numpy keeps its default pool."""
    import os

    assert _blas_threads('main') == '1 1'
    assert _blas_threads('main', OPENBLAS_NUM_THREADS='2') == '2 2'
    assert [cli.threads_option(a) for a in (['--threads', '3'], ['--threads=2'], ['--threads', 'x'], ['--threads'],
                                            [])] == [3, 2, None, None, None]
    if (os.cpu_count() or 1) >= 2:
        assert _blas_threads('none').split()[0] == 'None' and int(_blas_threads('none').split()[1]) >= 2
