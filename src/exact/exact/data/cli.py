"""Convert between schema bags and other dataset formats: ``exact dataset export | import``.

    exact dataset export bags/reach --format lerobot --task "reach the cone" --out datasets/reach_lerobot
    exact dataset import datasets/reach_lerobot --format lerobot --out bags/from_lerobot

The command line only; the work is ``exact.data.lerobot`` (the LeRobotDataset v3.0 layout it writes and reads).
"""

from __future__ import annotations

import argparse
import sys

#: formats of --format
FORMATS = ('lerobot',)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``exact dataset``."""
    sub = parser.add_subparsers(dest='action', metavar='ACTION')
    sub.required = True
    exp = sub.add_parser('export', help='schema bags -> a dataset', description='Write bags as a dataset (LeRobot: '
                         'the LeRobotDataset v3.0 layout, images as PNG in the parquet data).')
    exp.add_argument('bags', nargs='+', metavar='BAGS', help='bags or directories of bags')
    exp.add_argument('--format', choices=FORMATS, default='lerobot', help='dataset format (default: lerobot)')
    exp.add_argument('--task', required=True, help='task description stored with every episode (LeRobot tasks)')
    exp.add_argument('--fps', type=int, default=10, help='frames per second of the bags (default: 10, the schema '
                     'rate)')
    exp.add_argument('--out', required=True, metavar='DIR', help='dataset folder to create')
    imp = sub.add_parser('import', help='a dataset -> schema bags', description='Write one schema bag per episode '
                         'of a dataset (LeRobot v2.x/v3.x with image features).')
    imp.add_argument('dataset', metavar='DIR', help='the dataset folder (holds meta/info.json)')
    imp.add_argument('--format', choices=FORMATS, default='lerobot', help='dataset format (default: lerobot)')
    imp.add_argument('--out', required=True, metavar='DIR', help='folder for the bags (episode_NNN)')
    for p in (exp, imp):
        p.add_argument('--no-progress', action='store_true', help='no progress bar')


def run(args: argparse.Namespace) -> int:
    """Entry point of ``exact dataset``."""
    from exact.data import lerobot
    from exact.data.bagio import BagError

    try:
        if args.action == 'export':
            info = lerobot.export_lerobot(args.bags, args.out, args.task, fps=args.fps,
                                          progress=not args.no_progress)
            n = info['total_episodes']
            print(f"exported {n} episode{'s' if n != 1 else ''} ({info['total_frames']} frames) to {args.out}")
        else:
            bags = lerobot.import_lerobot(args.dataset, args.out, progress=not args.no_progress)
            print(f"imported {len(bags)} episode{'s' if len(bags) != 1 else ''} into {args.out}")
    except (lerobot.DatasetError, BagError, OSError) as exc:
        print(f'exact dataset {args.action}: {exc}', file=sys.stderr)
        return 1
    return 0
