"""The frame tree, its URDF and the transform buffer against the arm kinematics (exact.machine)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exact.machine import forward_kinematics, load_excavator, mount_transform
from exact.machine.frames import (
    ExtrapolationError,
    FramesNotConnected,
    TransformBuffer,
    axis_rotation,
    frame_tree,
    matrix_from_quaternion,
    quaternion_from_matrix,
)
from exact.machine.params import ExcavatorParams
from exact.machine.urdf import main as urdf_main
from exact.machine.urdf import read_urdf, urdf_xml

P = load_excavator()


def urdf_chain(joints, q: dict[str, float], frame: str) -> np.ndarray:
    """base_link_T_frame (4, 4) composed from URDF joints alone (origin xyz/rpy, then the axis rotation)."""
    by_child = {j.child: j for j in joints}
    out = np.eye(4)
    while frame in by_child:
        j = by_child[frame]
        out = j.transform(q.get(j.name, 0.0)) @ out
        frame = j.parent
    assert frame == 'base_link'
    return out


def random_joints(rng, n: int) -> np.ndarray:
    return rng.uniform(P.joint_min, P.joint_max, size=(n, 4))


def test_urdf_round_trips_the_frame_tree_and_carries_the_parameter_file_limits():
    name, links, joints = read_urdf(urdf_xml(P))
    tree = frame_tree(P)
    assert name == 'excavator_21t' and links == tree.links
    assert joints == tree.joints
    moving = {j.name: j for j in joints if j.kind != 'fixed'}
    assert list(moving) == ['swing', 'boom', 'stick', 'bucket']
    for i, jn in enumerate(moving):
        assert (moving[jn].lower, moving[jn].upper, moving[jn].velocity) == (P.joint_min[i], P.joint_max[i],
                                                                              P.max_speed[i])
    assert {j.child for j in joints} >= {'camera_front', 'camera_front_optical', 'lidar', 'bucket_tip'}


def test_urdf_joints_place_every_arm_point_and_sensor_where_the_kinematics_does():
    _, _, joints = read_urdf(urdf_xml(P))
    rng = np.random.default_rng(3)
    for q in random_joints(rng, 50):
        qd = dict(zip(('swing', 'boom', 'stick', 'bucket'), q))
        fk = forward_kinematics(P, q)
        for frame, k in (('stick', 2), ('bucket', 3), ('bucket_tip', 4)):
            np.testing.assert_allclose(urdf_chain(joints, qd, frame)[:3, 3], fk[k], atol=1e-9)
        np.testing.assert_allclose(urdf_chain(joints, qd, 'lidar'), mount_transform(P.lidar_mount, q[0]), atol=1e-12)
        np.testing.assert_allclose(urdf_chain(joints, qd, 'camera_front'), mount_transform(P.camera_mount, q[0]),
                                   atol=1e-12)
    optical = urdf_chain(joints, {}, 'camera_front_optical')[:3, :3]
    body = mount_transform(P.camera_mount, 0.0)[:3, :3]
    np.testing.assert_allclose(optical[:, 2], body[:, 0], atol=1e-12)  # optical z = body x (the optical axis)
    np.testing.assert_allclose(optical[:, 1], -body[:, 2], atol=1e-12)  # optical y down


def test_an_unlimited_swing_is_a_continuous_joint():
    p = ExcavatorParams(joint_min=(-math.inf, *P.joint_min[1:]), joint_max=(math.inf, *P.joint_max[1:]))
    _, _, joints = read_urdf(urdf_xml(p))
    assert joints[0].kind == 'continuous' and joints[0].lower is None and joints[0].velocity == P.max_speed[0]


def test_read_urdf_names_what_is_malformed():
    good = urdf_xml(P)
    with pytest.raises(ValueError, match='not XML'):
        read_urdf('<robot')
    with pytest.raises(ValueError, match="link 'stick' is not defined"):
        read_urdf(good.replace('<link name="stick">', '<link name="stik">'))
    with pytest.raises(ValueError, match="joint 'boom'.*xyz="):
        read_urdf(good.replace('xyz="0.4 0.0 2.0"', 'xyz="0.4 nan"'))
    with pytest.raises(ValueError, match='prismatic'):
        read_urdf(good.replace('type="revolute"', 'type="prismatic"', 1))


def test_the_urdf_command_writes_the_file(tmp_path, capsys):
    out = tmp_path / 'x.urdf'
    assert urdf_main(['-o', str(out)]) == 0 and out.read_text() == urdf_xml(P)
    assert urdf_main(['--machine', str(tmp_path / 'missing.yaml')]) == 1
    assert 'missing.yaml' in capsys.readouterr().err


def test_quaternions_round_trip_rotations():
    rng = np.random.default_rng(0)
    for _ in range(200):
        m = np.eye(4)
        m[:3, :3] = axis_rotation(rng.normal(size=3), rng.uniform(-math.pi, math.pi))
        q = quaternion_from_matrix(m)
        assert q[3] >= 0 and np.linalg.norm(q) == pytest.approx(1.0)
        np.testing.assert_allclose(matrix_from_quaternion(q), m, atol=1e-12)


def filled_buffer(stamps_q) -> TransformBuffer:
    tree = frame_tree(P)
    buf = TransformBuffer(max_gap_s=0.25)
    for parent, child, m in tree.static_transforms():
        buf.set_transform(parent, child, m)
    for t, q in stamps_q:
        for parent, child, m in tree.joint_transforms(q):
            buf.set_transform(parent, child, m, t)
    return buf


def test_buffer_composes_and_interpolates_the_tree_at_a_stamp():
    q0, q1 = np.array([0.2, 0.3, 1.4, 1.0]), np.array([0.4, 0.5, 1.6, 1.2])
    buf = filled_buffer([(10.0, q0), (10.1, q1)])
    np.testing.assert_allclose(buf.lookup('map', 'lidar', 10.0), mount_transform(P.lidar_mount, 0.2), atol=1e-12)
    mid = buf.lookup('map', 'lidar', 10.05)  # halfway: swing 0.3 (slerp of a rotation about z is linear in angle)
    np.testing.assert_allclose(mid, mount_transform(P.lidar_mount, 0.3), atol=1e-9)
    tip = buf.lookup('base_link', 'bucket_tip', 10.1)[:3, 3]
    np.testing.assert_allclose(tip, forward_kinematics(P, q1)[4], atol=1e-9)
    lidar_T_camera = buf.lookup('lidar', 'camera_front', 10.0)  # across the tree, through upper_structure
    expected = np.linalg.inv(mount_transform(P.lidar_mount, 0.2)) @ mount_transform(P.camera_mount, 0.2)
    np.testing.assert_allclose(lidar_T_camera, expected, atol=1e-12)
    np.testing.assert_allclose(buf.lookup('map', 'lidar'), mount_transform(P.lidar_mount, 0.4), atol=1e-12)


def test_buffer_says_why_a_lookup_fails():
    buf = filled_buffer([(10.0, [0.0, 0.3, 1.4, 1.0]), (11.0, [0.1, 0.3, 1.4, 1.0])])
    with pytest.raises(ExtrapolationError, match='newer') as exc:
        buf.lookup('map', 'lidar', 11.5)
    assert exc.value.future
    with pytest.raises(ExtrapolationError, match='within 0.25 s') as exc:
        buf.lookup('map', 'lidar', 10.5)  # samples 1 s apart: not interpolated
    assert not exc.value.future
    with pytest.raises(ExtrapolationError) as exc:
        buf.lookup('map', 'lidar', 9.0)
    assert not exc.value.future
    np.testing.assert_allclose(buf.lookup('map', 'camera_front_optical', 10.0)[:3, 3],
                               mount_transform(P.camera_mount, 0.0)[:3, 3])
    with pytest.raises(FramesNotConnected, match="'odom'"):
        buf.lookup('odom', 'lidar', 10.0)
    with pytest.raises(ValueError, match='second one'):
        buf.set_transform('map', 'lidar', np.eye(4))
    with pytest.raises(ValueError, match='finite'):
        buf.set_transform('a', 'b', np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match='4 finite values'):
        frame_tree(P).joint_transforms([0.0, 0.1])


def test_buffer_forgets_samples_older_than_its_cache():
    buf = TransformBuffer(cache_s=1.0)
    for t in np.arange(0.0, 5.0, 0.1):
        buf.set_transform('base_link', 'upper_structure', np.eye(4), float(t))
    with pytest.raises(ExtrapolationError):
        buf.lookup('base_link', 'upper_structure', 3.0)
    buf.lookup('base_link', 'upper_structure', 4.0)
