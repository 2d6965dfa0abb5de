"""tools/render_urdf.py: the matplotlib renderer poses links from the URDF alone and draws the arm."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import matplotlib.image
import numpy as np

from exact.machine import forward_kinematics, load_excavator
from exact.machine.urdf import read_urdf, urdf_xml

ROOT = Path(__file__).resolve().parents[2]

spec = importlib.util.spec_from_file_location('render_urdf', ROOT / 'tools' / 'render_urdf.py')
render_urdf = importlib.util.module_from_spec(spec)
spec.loader.exec_module(render_urdf)


def test_renderer_poses_the_bucket_tip_where_the_kinematics_does_and_draws_each_pose(tmp_path):
    p = load_excavator()
    q = dict(zip(('swing', 'boom', 'stick', 'bucket'), (0.35, 0.48, 1.57, 1.51)))
    _, _, joints = read_urdf(urdf_xml(p))
    poses = render_urdf.link_poses(joints, q, 'base_link')
    np.testing.assert_allclose(poses['bucket_tip'][:3, 3], forward_kinematics(p, list(q.values()))[4], atol=1e-9)
    a = matplotlib.image.imread(render_urdf.render(urdf_xml(p), q, tmp_path / 'a.png'))
    b = matplotlib.image.imread(render_urdf.render(urdf_xml(p), {**q, 'boom': -0.5}, tmp_path / 'b.png'))
    assert a.shape == b.shape and a.shape[0] > 300
    assert np.mean(np.any(a != b, axis=-1)) > 0.01  # the boom moved in the picture


def test_render_command_refuses_a_bad_urdf(tmp_path, capsys):
    bad = tmp_path / 'bad.urdf'
    bad.write_text('<robot><joint name="j" type="revolute"><parent link="x"/><child link="y"/></joint></robot>')
    assert render_urdf.main(['--urdf', str(bad), '-o', str(tmp_path / 'x.png')]) == 1
    assert 'URDF joint' in capsys.readouterr().err and not (tmp_path / 'x.png').exists()
