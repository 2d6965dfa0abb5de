"""Pictures of an episode a person can check: a contact sheet and a bucket-trajectory plot.

The contact sheet shows the front camera and the dig/dump elevation crops at evenly spaced steps (the
paper's Fig. 0-2); the trajectory plot shows the bucket tip from forward kinematics of the recorded joints
in a top view and a side view, with the start and end marked (the paper's RViz trajectory figures).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

STREAM_LABELS = {'camera': 'front camera', 'dig': 'dig-zone elevation', 'dump': 'dump-zone elevation'}


def _save(fig, out: str | Path) -> Path:
    """Lay out ``fig``, write it as a PNG at ``out`` (folders made) and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def contact_sheet(bag: str | Path, out: str | Path, n_frames: int = 8, title: str | None = None) -> Path:
    """Write a PNG grid: one row per image stream, ``n_frames`` evenly spaced steps per row."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from exact.data import bagio

    ep = bagio.load_episode(bag)
    streams = [s for s in ('camera', 'dig', 'dump') if s in ep.images]
    if not streams:
        raise bagio.BagError(bag, 'no image topics to show (camera, elevation maps)')
    steps = np.linspace(0, len(ep) - 1, n_frames).round().astype(int)
    fig, axes = plt.subplots(len(streams), n_frames, figsize=(2.2 * n_frames, 1.9 * len(streams) + 0.5),
                             squeeze=False)
    for r, s in enumerate(streams):
        for c, k in enumerate(steps):
            ax = axes[r, c]
            try:
                ax.imshow(ep.images[s][int(k)])
            except IndexError:
                ax.text(0.5, 0.5, 'no frame', ha='center', va='center')
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f'step {k} ({ep.t[k] - ep.t[0]:.1f} s)', fontsize=8)
            if c == 0:
                ax.set_ylabel(STREAM_LABELS[s], fontsize=8)
    fig.suptitle(title or f'{Path(bag).name}: {len(ep)} steps', fontsize=10)
    return _save(fig, out)


def _draw_site(ax, worksite: str | Path | None) -> None:
    """Dig zone, dump zone and traffic cone in a top view."""
    from exact.world.worksite import load_worksite_config

    ter = load_worksite_config(worksite).terrain
    for zone, color, label in ((ter.dig_zone, 'saddlebrown', 'dig zone'), (ter.dump_zone, 'green', 'dump zone')):
        c = np.vstack([zone.corners(), zone.corners()[:1]])
        ax.fill(c[:, 0], c[:, 1], color=color, alpha=0.15)
        ax.plot(c[:, 0], c[:, 1], color=color, lw=1)
        ax.text(zone.center_x, zone.center_y, label, ha='center', va='center', fontsize=8, color=color)
    ax.plot(ter.cone.x, ter.cone.y, marker='^', color='orangered', ms=10, ls='', label='cone')


def trajectory_plot(bags: list[str | Path], out: str | Path, machine: str | Path | None = None,
                    worksite: str | Path | None = None, title: str | None = None) -> Path:
    """Write a PNG of the bucket-tip trajectory of one or more episodes: top view (x, y) and side view (r, z)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from exact.data import bagio
    from exact.machine import kinematics
    from exact.machine.params import load_excavator

    params = load_excavator(machine)
    fig, (top, side) = plt.subplots(1, 2, figsize=(12, 5))
    _draw_site(top, worksite)
    for i, bag in enumerate(bags):
        ep = bagio.load_episode(bag, topics=[bagio.schema.JOINT_STATES])
        tip = kinematics.bucket_tip(params, ep.joints)
        r = np.hypot(tip[:, 0], tip[:, 1])
        color = plt.cm.viridis(i / max(1, len(bags) - 1))
        label = Path(bag).name
        top.plot(tip[:, 0], tip[:, 1], color=color, lw=1.2, label=label)
        top.plot(tip[0, 0], tip[0, 1], 'o', color=color, ms=5)
        top.plot(tip[-1, 0], tip[-1, 1], 's', color=color, ms=6)
        side.plot(r, tip[:, 2], color=color, lw=1.2, label=label)
        side.plot(r[0], tip[0, 2], 'o', color=color, ms=5)
        side.plot(r[-1], tip[-1, 2], 's', color=color, ms=6)
    top.plot(0, 0, 'k+', ms=12)
    top.set_aspect('equal')
    top.set_xlabel('x forward [m]')
    top.set_ylabel('y left [m]')
    top.set_title('bucket tip, top view (o start, square end)')
    side.axhline(0, color='saddlebrown', lw=1)
    side.set_xlabel('horizontal distance from swing axis [m]')
    side.set_ylabel('height [m]')
    side.set_title('bucket tip, side view')
    if len(bags) <= 8:
        side.legend(fontsize=7)
    fig.suptitle(title or 'bucket trajectory')
    return _save(fig, out)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('bags', nargs='+', help='episode bags or directories of bags')
    p.add_argument('--out', '-o', default='figures', help='output directory (default: figures)')
    p.add_argument('--frames', type=int, default=8, help='frames per row of the contact sheet')
    p.add_argument('--machine', default=None, help='excavator parameter file (default params/machine/...)')


def run(args: argparse.Namespace) -> int:
    from exact.data import bagio

    paths = bagio.bag_paths(args.bags)
    out = Path(args.out)
    sheet = contact_sheet(paths[0], out / f'{paths[0].name}_contact_sheet.png', args.frames)
    traj = trajectory_plot(paths, out / 'bucket_trajectory.png', args.machine)
    print(f'wrote {sheet}\nwrote {traj}')
    return 0
