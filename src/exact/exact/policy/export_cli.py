"""Export a trained policy for onboard inference: ``exact export RUN -o DIR [--input-size HxW] [--data BAG]``.

    exact export runs/reach -o params/policies/reach_cpu --data bags/reach          # export + check
    exact export runs/reach -o out/reach_480 --input-size 480x640                   # resize inside the graph
    exact export runs/ddr -o out/ddr --execution ensemble:m=0.01                    # run with ACT's m by default
    exact export --check params/policies/reach_cpu --data bags/reach                # check an export again

Every member of RUN (a checkpoint, a run, a run of ``--members``) becomes ``member_<i>.onnx`` and a weights-only
``member_<i>.pt``; ``policy.json`` holds what inference needs besides the graph (inputs, normalisation, valve
decoding, execution, source revision). After an export, and with ``--check``, both backends (torch, the
reference, and onnxruntime) run every member on random inputs and on recorded steps of ``--data`` and the largest
difference of the normalised action chunks is printed (and stored in ``policy.json``); above 1e-4 the command
fails. The work is ``exact.policy.export``, imported when the command runs.
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``exact export``."""
    parser.add_argument('source', metavar='RUN', help='checkpoint file, run directory or run of members (or, with '
                        '--check and no -o, an export directory)')
    parser.add_argument('-o', '--out', metavar='DIR', help='export directory (created; files in it are replaced)')
    parser.add_argument('--input-size', type=_size, metavar='HxW', help='image size the exported graph takes, a '
                        "whole multiple of the model's (e.g. 480x640 for a 96x128 model: mean-pooled inside the "
                        "graph); default the model's")
    parser.add_argument('--execution', metavar='SPEC', help="the execution the export runs with unless told "
                        "otherwise: 'ensemble[:m=M]' or 'off' (the dig tasks' recipe: ensemble:m=0.01); default the "
                        "training config's")
    parser.add_argument('--check', action='store_true', help='only check an existing export (SOURCE) again')
    parser.add_argument('--data', nargs='+', default=[], metavar='BAG', help='bags whose recorded steps the check '
                        'feeds both backends (default: random inputs only)')
    parser.add_argument('--steps', type=int, default=20, help='recorded steps per bag in the check (default 20)')
    parser.add_argument('--threads', type=int, help='CPU threads of both backends (default: torch\'s)')


def run(args: argparse.Namespace) -> int:
    """Entry point of ``exact export``."""
    import torch
    from tqdm import tqdm

    from exact.data.bagio import BagError
    from exact.policy.checkpoint import CheckpointError
    from exact.policy.export import check_export, export_policy

    if args.threads:
        torch.set_num_threads(args.threads)
    if not args.out and not args.check:
        print('exact export: give -o DIR (export) or --check (check an export)', file=sys.stderr)
        return 2
    target = args.out or args.source
    try:
        if args.out:
            bar = tqdm(desc='export', unit='member', file=sys.stderr)

            def on_member(i: int, n: int) -> None:
                bar.total = n
                bar.update(i - bar.n)

            manifest = export_policy(args.source, args.out, input_size=args.input_size, on_member=on_member,
                                     execution=args.execution)
            bar.update(bar.total - bar.n)
            bar.close()
            images, ex = manifest['inputs']['images'], manifest['execution']
            print(f"exported {len(manifest['members'])} member(s) of {args.source} to {args.out}: streams "
                  f"{images['streams']}, input {images['input_height']}x{images['input_width']} (model "
                  f"{images['model_height']}x{images['model_width']}), chunk {ex['chunk_size']}, execution "
                  f"{ex['temporal_ensemble_mode']} m={ex['temporal_ensemble_m']:g}")
        result = check_export(target, bags=args.data, steps=args.steps, threads=args.threads)
    except (BagError, CheckpointError, FileNotFoundError, ValueError) as exc:
        print(f'exact export: {exc}', file=sys.stderr)
        return 1
    print(f"check: torch vs onnxruntime on {result['random_inputs']} random inputs and {result['recorded_steps']} "
          f"recorded steps, {result['members']} member(s): largest difference "
          f"{result['max_abs_diff_normalised']:.2e} (normalised), {result['max_abs_diff_decoded']:.3g} in data units; "
          f"{result['max_ratio_to_tolerance']:.2f} of the tolerance {result['tolerance']:.0e} + "
          f"{result['rtol']:.0e} x |value| -> {'OK' if result['ok'] else 'FAILED'}")
    return 0 if result['ok'] else 1


def _size(text: str) -> tuple[int, int]:
    from exact.sim.generate import parse_resolution

    return parse_resolution(text)


__all__ = ['add_arguments', 'run']
