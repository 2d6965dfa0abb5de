"""The valve-model workbench on the command line: exact model fit | compare | diagnose | report | excite.

    exact model fit BAGS... --model 'linear+delay' -o fitted.yaml
    exact model compare BAGS... --model paper_linear --model linear --model fitted.yaml
    exact model diagnose BAGS... --model fitted.yaml [--candidate my_effects.py:Stiction]
    exact model report BAGS... --model linear --model fitted.yaml -o report.html
    exact model excite OUT --plant 'paper_linear+delay@boom(delay_s=0.3)'   # record a sysid session

BAGS are bags or directories of bags holding /excavator/valve_cmd and /excavator/joint_states; ``--signal
oil_temperature=/excavator/oil_temperature:temperature`` adds a measured signal (any numeric field). A --model is
a spec ('linear+dead_zone@boom', fitted on the fit episodes) or a plant / model YAML (used as it is; see
``exact.workbench.spec``). ``--json`` prints a machine-readable result instead of text. Warnings about
dropped data go to stderr. Exit status: 0 ok, 2 bad input (named in the message).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings

from exact.jsonutil import json_safe

_HELP = {
    'fit': 'fit a model (linear base + effects, or a model YAML) per joint and write its YAML',
    'compare': 'several models against the measurements on held-out episodes, side by side',
    'diagnose': 'where a model fails, which effect is missing, what stays unexplained',
    'report': 'one self-contained HTML page: comparison, time series, residuals, diagnosis',
    'excite': 'record a system-identification session on the virtual excavator (bags)',
}


def _data_args(p: argparse.ArgumentParser) -> None:
    p.add_argument('bags', nargs='+', help='bags or directories of bags')
    p.add_argument('--holdout', type=float, default=0.25,
                   help='fraction of the episodes held out for scoring (default 0.25; one bag: its last part)')
    p.add_argument('--dt', type=float, default=0.1, help='model control period / data grid [s] (default 0.1)')
    p.add_argument('--max-gap', type=float, default=0.25, help='gap that splits a recording [s] (default 0.25)')
    p.add_argument('--payload-topic', default=None,
                   help='topic with the payload (std_msgs Float64/Float32); without it payload is not diagnosable')
    p.add_argument('--signal', action='append', default=[], metavar='NAME=TOPIC[:FIELD]',
                   help='a measured signal effects may use and diagnose tests, e.g. '
                        "'oil_temperature=/excavator/oil_temperature:temperature' (field default by type: "
                        'Temperature temperature, FluidPressure fluid_pressure, Float64 data); repeatable; '
                        'time since the start of each recording is always a signal')
    p.add_argument('--no-limits', action='store_true',
                   help='no joint limits in free runs (default: the machine file params/machine/excavator_21t.yaml)')
    p.add_argument('--skip-bad', action='store_true', help='skip unusable bags with a warning instead of failing')
    p.add_argument('--polish', action='store_true',
                   help='free-run polish of every fit (output error; see exact.workbench.fitting; default off)')
    p.add_argument('--json', action='store_true', help='print a machine-readable JSON result')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Sub-subcommands of ``exact model``."""
    sub = parser.add_subparsers(dest='model_command', metavar='ACTION')
    sub.required = True
    p = sub.add_parser('fit', help=_HELP['fit'], description=_HELP['fit'])
    _data_args(p)
    p.add_argument('--model', required=True, help="spec such as 'linear+delay@boom' or a model YAML")
    p.add_argument('-o', '--output', required=True, help='model YAML to write (loadable by the simulator)')
    p.add_argument('--fix', action='append', default=[], metavar='PATTERN',
                   help="hold parameters at their start values, e.g. 'delay.*' (repeatable)")
    p.add_argument('--free', action='append', default=[], metavar='PATTERN',
                   help="fit parameters an effect holds fixed for identifiability, e.g. 'geometry.*.c2'")
    p = sub.add_parser('compare', help=_HELP['compare'], description=_HELP['compare'])
    _data_args(p)
    p.add_argument('--model', action='append', required=True, help='a model (repeat for several)')
    p.add_argument('--refit', action='store_true', help='refit plant/YAML models too (default: used as given)')
    p = sub.add_parser('diagnose', help=_HELP['diagnose'], description=_HELP['diagnose'])
    _data_args(p)
    p.add_argument('--model', required=True, help='the model to diagnose (spec or YAML)')
    p.add_argument('--candidate', action='append', default=[], metavar='EFFECT',
                   help="extra candidate effect, e.g. 'my_effects.py:Stiction' or 'plugin:pkg.mod:Class'")
    p.add_argument('--only', action='append', default=None, metavar='EFFECT', help='try only these candidates')
    p = sub.add_parser('report', help=_HELP['report'], description=_HELP['report'])
    _data_args(p)
    p.add_argument('--model', action='append', required=True, help='a model (repeat for several)')
    p.add_argument('--diagnose', type=int, default=0, metavar='N',
                   help='which --model to diagnose, 1-based (default: the last)')
    p.add_argument('--candidate', action='append', default=[], metavar='EFFECT', help='extra candidate effect')
    p.add_argument('-o', '--output', required=True, help='HTML file to write')
    p = sub.add_parser('excite', help=_HELP['excite'], description=_HELP['excite'])
    p.add_argument('out', help='folder for the bags')
    p.add_argument('--plant', default='realistic',
                   help="valve model of the virtual excavator: plant name, model YAML or spec such as "
                        "'paper_linear+delay@boom(delay_s=0.3)' (default: realistic)")
    p.add_argument('--episodes', type=int, default=8, help='episodes (bags) (default: 8)')
    p.add_argument('--steps', type=int, default=300, help='steps of 0.1 s per episode (default: 300)')
    p.add_argument('--seed', type=int, default=0, help='seed (default: 0)')
    p.add_argument('--oil-start', type=float, nargs=2, default=None, metavar=('FIRST', 'LAST'),
                   help='oil temperature at the start of the first and the last episode [degC], spread evenly '
                        '(a session over a warm-up; default: warm, held at the 50 degC thermostat)')
    p.add_argument('--overwrite', action='store_true', help='replace existing bags')
    p.add_argument('--json', action='store_true', help='print a machine-readable JSON result')


def _load(args: argparse.Namespace):
    from exact.workbench.data import LoadOptions, SignalSpec, load_dataset

    opts = LoadOptions(dt=args.dt, max_gap=args.max_gap, holdout=args.holdout, payload_topic=args.payload_topic,
                       skip_bad=args.skip_bad, limits=None if args.no_limits else 'machine',
                       signals=tuple(SignalSpec.parse(x) for x in args.signal))
    return load_dataset(args.bags, opts)


def _run(args: argparse.Namespace) -> tuple[str, dict]:
    """(text, JSON result) of one action."""
    from exact.hydraulics import save_model
    from exact.workbench import diagnosis, excitation, htmlreport, metrics
    from exact.workbench.fitting import fit_model

    cmd = args.model_command
    if cmd == 'excite':
        session = excitation.ExcitationConfig(episodes=args.episodes, steps=args.steps, seed=args.seed,
                                              **excitation.oil_session(args.oil_start))
        log = excitation.excite(args.plant, args.out, session, overwrite=args.overwrite)
        text = (f'recorded {len(log.bags)} episodes, {log.steps} steps on the virtual excavator with plant '
                f'{args.plant!r} into {args.out} (steps with a joint at its limit: {log.limit_steps})')
        return text, {'out': str(args.out), 'plant': args.plant, 'bags': [str(b) for b in log.bags],
                      'steps': log.steps, 'limit_steps': log.limit_steps}
    ds = _load(args)
    if cmd == 'fit':
        out = fit_model(args.model, ds, fix=args.fix, free=args.free, polish=args.polish)
        save_model(out.model, args.output)
        ev = metrics.evaluate(out.model, ds.view('heldout'))
        comp = metrics.Comparison([out], [ev], ds.summary())
        text = '\n'.join([f'fitted {args.model!r} on {ds.summary()["fit"]["segments"]} segments in '
                          f'{out.seconds:.2f} s; wrote {args.output}', out.model.describe(), '', comp.format()])
        return text, {'model': args.model, 'output': str(args.output), 'params': out.model.params(),
                      'fit_one_step_rmse': dict(zip(('swing', 'boom', 'stick', 'bucket'), out.rmse.tolist())),
                      'heldout': {'free_run': ev.free_run.to_dict(), 'one_step': ev.one_step.to_dict()},
                      'notes': out.notes, 'seconds': out.seconds, 'data': ds.summary()}
    if cmd == 'compare':
        comp = metrics.compare(ds, args.model, refit=args.refit, polish=args.polish)
        return comp.format(), comp.to_dict()
    if cmd == 'diagnose':
        dg = diagnosis.diagnose(ds, args.model, candidates=args.candidate, only=args.only,
                                config=diagnosis.DiagnoseConfig(polish=args.polish))
        return dg.format(), dg.to_dict()
    if cmd == 'report':
        idx = args.diagnose - 1 if args.diagnose else len(args.model) - 1
        if not 0 <= idx < len(args.model):
            raise ValueError(f'--diagnose {args.diagnose}: there are {len(args.model)} models')
        path, comp, dg = htmlreport.report(ds, args.model, args.output, idx, args.candidate, polish=args.polish)
        text = f'{comp.format()}\n\n{dg.format()}\n\nwrote {path}'
        return text, {'output': str(path), 'comparison': comp.to_dict(), 'diagnosis': dg.to_dict()}
    raise ValueError(f'unknown action {cmd!r}')


def run(args: argparse.Namespace) -> int:
    """Run ``exact model <action>``; returns the exit status."""
    from exact.config import ConfigError
    from exact.data.bagio import BagError
    from exact.workbench.data import DataWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always', DataWarning)
        try:
            text, result = _run(args)
        except (BagError, ConfigError, ValueError, KeyError, FileNotFoundError) as exc:
            for w in caught:
                if issubclass(w.category, DataWarning):
                    print(f'warning: {w.message}', file=sys.stderr)
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            print(f'exact model {args.model_command}: error: {msg}', file=sys.stderr)
            return 2
    for w in caught:
        if issubclass(w.category, DataWarning):
            print(f'warning: {w.message}', file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    try:
        print(json.dumps(json_safe(result), indent=2) if getattr(args, 'json', False) else text)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. piped into head: not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m exact.workbench.cli``), same as ``exact model``."""
    parser = argparse.ArgumentParser(prog='exact model', description=(__doc__ or '').strip().splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
