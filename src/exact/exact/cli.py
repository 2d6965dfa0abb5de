"""The ``exact`` command line: ``exact generate | figures | train | eval | export | model ...``.

Each subcommand's module exposes ``add_arguments(parser)`` and ``run(args) -> int`` and stays light: the policy
commands are command-line modules of their own (``exact.policy.training.cli``, ``exact.policy.eval.cli``) whose
``run`` imports the implementation, so that ``exact --help`` stays fast (no torch).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

#: subcommand -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    'generate': ('exact.sim.generate', 'generate demonstration bags with the virtual excavator'),
    'figures': ('exact.sim.figures', 'contact sheet and bucket-trajectory plot of an episode bag'),
    'train': ('exact.policy.training.cli',
              'train an ACT policy on episode bags (checkpoints, loss curve, metrics; DDP)'),
    'eval': ('exact.policy.eval.cli', 'evaluate a policy: paper protocol, closed loop, spectra, baselines, report'),
    'export': ('exact.policy.export_cli', 'export a policy (every member) to ONNX + policy.json and check it '
               'against torch'),
    'pretest': ('exact.policy.pretest.cli', 'pretest a policy against a machine from its bags: fit its valve model, '
                'closed loop on it, predicted success, go / no-go'),
    'model': ('exact.workbench.cli', 'valve-model workbench: fit, compare, diagnose and report models on bags'),
    'dataset': ('exact.data.cli', 'export bags as a LeRobot dataset, or import one as bags'),
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; with ``command``, only that subcommand's module is imported (the others stay stubs)."""
    parser = argparse.ArgumentParser(prog='exact', description='ExACT: autonomous excavation with ACT.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    for name, (module, help_text) in COMMANDS.items():
        if command is not None and name != command:
            sub.add_parser(name, help=help_text)
            continue
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            if command == name:
                raise
            sub.add_parser(name, help=f'{help_text} (unavailable: {exc})')
            continue
        first = (mod.__doc__ or help_text).strip().splitlines()[0]
        p = sub.add_parser(name, help=help_text, description=first.replace('``', ''))  # no RST markup in --help
        mod.add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


#: Environment variables of the BLAS / OpenMP pools numpy and scipy load (read once, when numpy is imported)
BLAS_THREAD_VARIABLES: tuple[str, ...] = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


def limit_blas_threads(threads: int | None) -> None:
    """``--threads N`` holds for numpy's BLAS too (unless its variables are set): on shared cores its default pool
    of one thread per core spins between calls and starves the other processes (a LiDAR scan's small matrix
    products took 3x longer beside two campaign processes; the results are the same to the bit). Must run before
    numpy is imported (the subcommands import it only when they run)."""
    if not threads or 'numpy' in sys.modules:
        return
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, str(int(threads)))


def threads_option(argv: list[str]) -> int | None:
    """The value of ``--threads N`` / ``--threads=N`` in ``argv`` (None if absent or not a whole number: the
    subcommand's parser then says what is wrong)."""
    for i, arg in enumerate(argv):
        value = argv[i + 1] if arg == '--threads' and i + 1 < len(argv) else (
            arg.split('=', 1)[1] if arg.startswith('--threads=') else None)
        if value is not None:
            try:
                return int(value)
            except ValueError:
                return None
    return None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith('-')), None)
    limit_blas_threads(threads_option(argv))  # before parsing: option types may import numpy (--render-resolution)
    args = build_parser(command if command in COMMANDS else None).parse_args(argv)
    try:
        return int(args._module.run(args) or 0)
    except KeyboardInterrupt:
        print('interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
