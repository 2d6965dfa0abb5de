#!/usr/bin/env python3
"""Draw a URDF at joint positions with matplotlib: each link's box visual posed by the URDF's own joints.

    tools/run.sh python tools/render_urdf.py [--urdf FILE] [--joints SWING BOOM STICK BUCKET] [-o docs/urdf_arm.png]

Without --urdf it renders the URDF generated from params/machine/excavator_21t.yaml. Only the URDF text is read
(links, box visuals, joint origins, axes): the picture shows what RViz or Foxglove would place from it.
"""

from __future__ import annotations

import argparse
import sys
from itertools import product
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from exact.machine.urdf import read_urdf, urdf_xml  # noqa: E402

# faces of a box by corner index (corners ordered by the signs of x, y, z)
_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))


def link_poses(joints, q: dict[str, float], root: str) -> dict[str, np.ndarray]:
    """root_T_link (4, 4) of every link reachable from ``root`` through the URDF joints at positions ``q``."""
    poses = {root: np.eye(4)}
    pending = list(joints)
    while pending:
        ready = [j for j in pending if j.parent in poses]
        if not ready:
            break  # links not under root
        for j in ready:
            poses[j.child] = poses[j.parent] @ j.transform(q.get(j.name, 0.0))
            pending.remove(j)
    return poses


def render(text: str, q: dict[str, float], out: Path, title: str = '') -> Path:
    """Render the URDF ``text`` at joint positions ``q`` [rad] into the PNG ``out``."""
    name, links, joints = read_urdf(text)
    children = {j.child for j in joints}
    root = next(link.name for link in links if link.name not in children)
    poses = link_poses(joints, q, root)
    fig = plt.figure(figsize=(9, 6), dpi=110)
    ax = fig.add_subplot(projection='3d')
    for link in links:
        if link.visual is None or link.name not in poses:
            continue
        half = 0.5 * np.asarray(link.visual.size)
        corners = np.array([np.asarray(link.visual.xyz) + half * s for s in product((-1, 1), repeat=3)])
        world = (poses[link.name] @ np.c_[corners, np.ones(8)].T).T[:, :3]
        ax.add_collection3d(Poly3DCollection([world[list(f)] for f in _FACES], facecolor=link.visual.color[:3],
                                             edgecolor='k', linewidth=0.4, alpha=0.85))
    for frame, color in (('camera_front', 'tab:blue'), ('lidar', 'tab:red'), ('bucket_tip', 'tab:green')):
        if frame in poses:
            p, x = poses[frame][:3, 3], poses[frame][:3, 0]
            ax.quiver(*p, *x, length=1.0, color=color, linewidth=2)
            ax.text(*p, f' {frame}', color=color, fontsize=8)
    ax.set(xlim=(-4, 10), ylim=(-7, 7), zlim=(0, 9), xlabel='x [m]', ylabel='y [m]', zlabel='z [m]')
    ax.set_box_aspect((14, 14, 9))
    ax.view_init(elev=18, azim=-60)
    ax.set_title(title or f'{name}: ' + ', '.join(f'{k} {v:.2f}' for k, v in q.items()) + ' rad', fontsize=9)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, bbox_inches='tight')
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--urdf', help='URDF file (default: generated from params/machine/excavator_21t.yaml)')
    ap.add_argument('--joints', type=float, nargs=4, default=(0.35, 0.48, 1.57, 1.51), metavar=('SWING', 'BOOM',
                                                                                              'STICK', 'BUCKET'))
    ap.add_argument('-o', '--out', default='docs/urdf_arm.png')
    a = ap.parse_args(argv)
    try:
        text = Path(a.urdf).read_text() if a.urdf else urdf_xml()
        out = render(text, dict(zip(('swing', 'boom', 'stick', 'bucket'), a.joints)), Path(a.out))
    except (OSError, ValueError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    print(out)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
