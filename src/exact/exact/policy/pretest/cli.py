"""Pretest a policy against a machine from its bags: ``exact pretest --policy RUN --bags DIR [-o OUT]``.

    exact model excite data/m_sysid --plant worn --episodes 4            # stands for a recording over RC
    exact pretest --policy runs/ship/export --bags data/m_sysid -o out/pretest_m --adapt
    exact pretest --policy runs/ship/export --bags data/m_sysid --model 'linear+delay+dead_zone' --data runs/ship/data

Fits the machine's valve model with the workbench (``--model`` spec, or ``auto``: diagnose rounds), runs the
policy closed loop on it in the virtual excavator (and on Eq. 1 fitted to the same bags; with ``--data`` also the
paper's open-loop protocol), and prints the predicted success with its 95 % interval, the failure modes and a
go / no-go against ``--threshold``. Writes ``pretest.json``, ``report.html``, ``fitted.yaml`` (the model
``act_policy -p machine_model:=`` and ``exact eval --machine-model`` take) and the fit rounds' YAML in OUT.
The work is ``exact.policy.pretest.pretest``, imported when the command runs.
"""

from __future__ import annotations

import argparse
import json
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``exact pretest``."""
    parser.add_argument('--policy', required=True, nargs='+', metavar='RUN', help='run, run of members, export '
                        'directory or checkpoint (several: averaged, as exact eval)')
    parser.add_argument('--bags', required=True, nargs='+', metavar='DIR', help="the machine's measurement bags "
                        '(/excavator/valve_cmd + /excavator/joint_states), e.g. an exact model excite session')
    parser.add_argument('-o', '--out', metavar='DIR', default='pretest', help='output directory (default: pretest)')
    parser.add_argument('--model', default='auto', help="valve-model spec fitted to the bags, a model YAML, or "
                        "'auto' (default): Eq. 1, then the workbench's diagnose suggestions round by round")
    parser.add_argument('--candidate', action='append', default=[], metavar='EFFECT', help='a user effect the '
                        "auto rounds' diagnosis tries too, e.g. my_effects.py:Stiction (repeatable; as exact model "
                        'diagnose --candidate)')
    parser.add_argument('--rounds', type=int, default=6, help='most diagnose rounds with --model auto (default 6)')
    parser.add_argument('--episodes', type=int, default=20, help='closed-loop start states per row (default 20)')
    parser.add_argument('--seed-base', type=int, default=1_000_000, help='episode i starts from seed SEED_BASE + i '
                        '(default 1000000, as exact eval)')
    parser.add_argument('--threshold', type=float, default=0.7, help='success rate needed for a go: go when the '
                        '95 %% interval lies above it (default 0.7)')
    parser.add_argument('--adapt', action='store_true', help='also run the policy with its valve commands decoded '
                        'for the fitted model (act_policy -p machine_model:=fitted.yaml)')
    parser.add_argument('--training-plant', default='realistic', help='plant the demonstrations were recorded on, '
                        'the reference of --adapt (default realistic)')
    parser.add_argument('--no-hold-drift', action='store_true', help="with --adapt: leave the fitted model's drift at "
                        'neutral (a cylinder leak) to the policy instead of holding it with the valve')
    parser.add_argument('--spread', action='store_true', help="also run the policy on the fitted model's "
                        'jackknife models (refit without each fit episode): how far the parameter uncertainty moves '
                        'the predicted count (one more closed-loop row per fit episode)')
    parser.add_argument('--no-eq1', action='store_true', help='skip the comparison row on Eq. 1 fitted to the bags')
    parser.add_argument('--data', nargs='+', metavar='DIR', help="the policy's demonstration bags: adds the paper's "
                            'open-loop protocol on the held-out one (Eq. 1 and the fitted model)')
    parser.add_argument('--truth', metavar='PLANT', help='validation only: also run on this plant as the machine '
                        'itself (a real pretest has no such thing)')
    parser.add_argument('--signal', action='append', default=[], metavar='NAME=TOPIC[:FIELD]', help='a measured '
                        'signal of the bags, as exact model --signal')
    parser.add_argument('--holdout', type=float, default=0.25, help='fraction of the bags held out for scoring '
                        'the models (default 0.25)')
    parser.add_argument('--task', help="task (default: the policy's)")
    parser.add_argument('--max-steps', type=int, help="closed-loop step limit (default: the task's)")
    parser.add_argument('--still-s', type=float, default=2.0, help='end an episode once the machine stood still '
                        'this long [s] (default 2)')
    parser.add_argument('--render-resolution', type=_resolution, metavar='HxW', help="render size (default: the "
                        "--data bags', else the policy's input)")
    parser.add_argument('--execution', metavar='SPEC', help="how the policy's chunks are executed in every row, as "
                        "act_policy -p execution:=SPEC (e.g. ensemble:m=0.01, the dig tasks' recipe; default: the "
                        "checkpoint's own)")
    parser.add_argument('--backend', choices=('torch', 'onnxruntime'), default='torch', help='inference runtime')
    parser.add_argument('--threads', type=int, help='torch CPU threads (use 1 on a shared machine)')
    parser.add_argument('--device', default='cpu', help='torch device (default cpu)')
    parser.add_argument('--json', action='store_true', help='print the result as JSON on stdout')
    parser.add_argument('--no-progress', action='store_true', help='no progress bars')


def run(args: argparse.Namespace) -> int:
    """Entry point of ``exact pretest``."""
    from exact.config import ConfigError
    from exact.data.bagio import BagError
    from exact.policy.checkpoint import CheckpointError
    from exact.policy.pretest.pretest import PretestConfig, format_result, pretest

    try:
        config = PretestConfig(model=args.model, rounds=args.rounds, episodes=args.episodes,
                               seed_base=args.seed_base, threshold=args.threshold, adapt=args.adapt,
                               hold_drift=not args.no_hold_drift, training_plant=args.training_plant,
                               eq1=not args.no_eq1, truth=args.truth, signals=tuple(args.signal),
                               holdout=args.holdout, max_steps=args.max_steps, still_s=args.still_s,
                               render_resolution=args.render_resolution, backend=args.backend,
                               threads=args.threads, device=args.device, execution=args.execution,
                               candidates=tuple(args.candidate), spread=args.spread)
        result = pretest(args.policy, args.bags, args.out, config, data=args.data, task=args.task,
                         progress=not args.no_progress)
    except (BagError, CheckpointError, ConfigError, FileNotFoundError, ValueError) as exc:
        print(f'exact pretest: {exc}', file=sys.stderr)
        return 1
    print(json.dumps(result, indent=2) if args.json else format_result(result))
    return 0


def _resolution(text: str) -> tuple[int, int]:
    from exact.sim.generate import parse_resolution

    return parse_resolution(text)


__all__ = ['add_arguments', 'run']
