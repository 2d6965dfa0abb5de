"""Excavator parameters, forward/inverse kinematics, sensor mounts and speed-limited paths."""

import math

import numpy as np
import pytest

from exact.config import ConfigError, read_yaml, write_yaml
from exact.machine import (
    BOOM_FOOT,
    BOOM_TIP,
    BUCKET_TIP,
    STICK_TIP,
    ExcavatorParams,
    IKError,
    bucket_openness,
    bucket_pitch,
    bucket_tip,
    forward_kinematics,
    inverse_kinematics,
    load_excavator,
    mount_transform,
    mouth_angle,
    params_dir,
    within_limits,
)
from exact.machine.motion import joint_path, tip_line_path

P = ExcavatorParams()


def test_yaml_equals_defaults_and_is_21t_class():
    p = load_excavator()
    assert p == P
    assert 5.0 < p.boom_length < 6.5 and 2.5 < p.stick_length < 3.2 and 1.2 < p.bucket_length < 1.8
    assert p.joint_min[1:] == (-1.05, 0.68, -0.96) and p.joint_max[1:] == (0.79, 2.76, 2.19)
    assert 0.8 <= p.bucket_capacity <= 1.3


def test_bad_yaml_names_file_and_key(tmp_path):
    data = read_yaml(params_dir() / 'machine/excavator_21t.yaml')
    data['boom_lenght'] = 5.0
    path = tmp_path / 'bad.yaml'
    write_yaml(path, data)
    with pytest.raises(ConfigError, match=r'bad\.yaml.*boom_lenght'):
        load_excavator(path)
    data.pop('boom_lenght')
    data['joint_min'] = [0.0, 1.0, 0.68, -0.96]  # boom min above its max
    write_yaml(path, data)
    with pytest.raises(ConfigError, match=r'bad\.yaml.*joint_min\[1\]'):
        load_excavator(path)
    data['joint_min'] = [0.0, -1.0, 0.68]
    write_yaml(path, data)
    with pytest.raises(ConfigError, match='joint_min must have 4 values'):
        load_excavator(path)


def test_unlimited_swing_allowed_but_not_other_joints():
    ExcavatorParams(joint_min=(-math.inf, -1.05, 0.68, -0.96), joint_max=(math.inf, 0.79, 2.76, 2.19))
    with pytest.raises(ValueError, match='only swing'):
        ExcavatorParams(joint_min=(-math.pi, -math.inf, 0.68, -0.96))


def test_fk_all_zero_is_one_horizontal_line():
    pts = forward_kinematics(P, [0.0, 0.0, 0.0, 0.0])
    x0, z0 = P.boom_foot_x, P.boom_foot_z
    np.testing.assert_allclose(pts[0], [0, 0, 0])
    np.testing.assert_allclose(pts[BOOM_FOOT], [x0, 0, z0])
    np.testing.assert_allclose(pts[BOOM_TIP], [x0 + 5.7, 0, z0])
    np.testing.assert_allclose(pts[STICK_TIP], [x0 + 5.7 + 2.9, 0, z0])
    np.testing.assert_allclose(pts[BUCKET_TIP], [x0 + 5.7 + 2.9 + 1.5, 0, z0], atol=1e-12)


def test_fk_boom_up_and_relative_angles():
    x0, z0 = P.boom_foot_x, P.boom_foot_z
    pts = forward_kinematics(P, [0.0, math.pi / 2, 0.0, 0.0])
    np.testing.assert_allclose(pts[BOOM_TIP], [x0, 0, z0 + 5.7], atol=1e-12)
    np.testing.assert_allclose(pts[BUCKET_TIP], [x0, 0, z0 + 10.1], atol=1e-12)
    # boom up, stick folded +90 deg: stick points forward (clockwise from the boom)
    pts = forward_kinematics(P, [0.0, math.pi / 2, math.pi / 2, 0.0])
    np.testing.assert_allclose(pts[STICK_TIP], [x0 + 2.9, 0, z0 + 5.7], atol=1e-12)
    # ... and bucket curled +90 deg: bucket points down
    pts = forward_kinematics(P, [0.0, math.pi / 2, math.pi / 2, math.pi / 2])
    np.testing.assert_allclose(pts[BUCKET_TIP], [x0 + 2.9, 0, z0 + 5.7 - 1.5], atol=1e-12)
    assert bucket_pitch([0.0, math.pi / 2, math.pi / 2, math.pi / 2]) == pytest.approx(-math.pi / 2)


def test_fk_swing_rotates_about_z_and_is_vectorised():
    q = np.array([0.0, 0.3, 1.2, 0.8])
    tip0 = bucket_tip(P, q)
    qs = np.tile(q, (5, 1))
    qs[:, 0] = np.linspace(-2.0, 2.0, 5)
    tips = bucket_tip(P, qs)
    assert tips.shape == (5, 3)
    r0 = math.hypot(tip0[0], tip0[1])
    np.testing.assert_allclose(np.hypot(tips[:, 0], tips[:, 1]), r0)
    np.testing.assert_allclose(tips[:, 2], tip0[2])
    np.testing.assert_allclose(np.arctan2(tips[:, 1], tips[:, 0]), qs[:, 0])
    assert forward_kinematics(P, qs.reshape(5, 1, 4)).shape == (5, 1, 5, 3)
    with pytest.raises(ValueError, match='shape'):
        forward_kinematics(P, [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match='finite'):
        forward_kinematics(P, [0.0, np.nan, 1.0, 1.0])


def test_mouth_convention():
    carry = np.array(P.rest_pose)  # curled
    assert bucket_openness(carry) < -0.5 and mouth_angle(carry) > 0.5
    dump = inverse_kinematics(P, [0.0, 6.5, 2.5], 0.0, adjust_pitch=True).q  # as open as the limits allow
    assert bucket_openness(dump) > 0.8
    dig = np.array([0.0, 0.2, 1.5, 0.2])  # bucket roughly vertical, mouth towards the machine
    assert abs(abs(float(mouth_angle(dig))) - math.pi) < 0.6


def test_ik_round_trip_random_reachable():
    rng = np.random.default_rng(1)
    lo, hi = np.array(P.joint_min), np.array(P.joint_max)
    q = lo + (hi - lo) * rng.random((2000, 4))
    q[:, 0] = rng.uniform(-3.0, 3.0, 2000)
    tips = bucket_tip(P, q)
    ahead = tips[:, 0] * np.cos(q[:, 0]) + tips[:, 1] * np.sin(q[:, 0]) > 0.3  # IK's domain: tip ahead of the axis
    q, tips = q[ahead][:500], tips[ahead][:500]
    assert len(q) == 500
    res = inverse_kinematics(P, tips, bucket_pitch(q))
    assert res.ok.all() and res.within_limits.all() and res.in_reach.all()
    err = np.linalg.norm(bucket_tip(P, res.q) - tips, axis=-1)
    assert err.max() < 1e-3 and res.position_error.max() < 1e-6
    np.testing.assert_allclose(res.q, q, atol=1e-6)


def test_ik_out_of_reach_best_effort_and_strict():
    res = inverse_kinematics(P, [15.0, 0.0, 1.0], 0.0)
    assert not res.ok and not res.in_reach
    assert within_limits(P, res.q)
    assert res.position_error > 4.0
    with pytest.raises(IKError, match='out of reach'):
        inverse_kinematics(P, [[6.0, 0.0, 0.0], [15.0, 0.0, 1.0]], -2.0, strict=True)
    res = inverse_kinematics(P, [[6.0, 0.0, 0.0], [15.0, 0.0, 1.0]], -2.0)
    assert res.ok.tolist() == [True, False]


def test_ik_adjust_pitch_to_limits():
    tip = [0.0, 6.5, 2.5]
    plain = inverse_kinematics(P, tip, 0.0)
    assert not plain.ok and not plain.within_limits  # mouth straight down needs bucket < -0.96 here
    with pytest.raises(IKError, match='joint limits'):
        inverse_kinematics(P, tip, 0.0, strict=True)
    adj = inverse_kinematics(P, tip, 0.0, adjust_pitch=True)
    assert adj.ok and adj.pitch_adjusted and adj.position_error < 1e-6
    assert adj.q[3] == pytest.approx(P.joint_min[3], abs=1e-6)  # as open as possible
    assert within_limits(P, adj.q)


def test_ik_swing_hint_unwraps():
    p = ExcavatorParams(joint_min=(-math.inf, -1.05, 0.68, -0.96), joint_max=(math.inf, 0.79, 2.76, 2.19))
    tip = [-6.0, -0.01, 0.5]  # just past -pi from +pi
    plain = inverse_kinematics(p, tip, -2.0)
    assert plain.q[0] == pytest.approx(math.atan2(-0.01, -6.0))
    hinted = inverse_kinematics(p, tip, -2.0, swing_hint=3.1)
    assert hinted.q[0] == pytest.approx(math.atan2(-0.01, -6.0) + 2 * math.pi)
    assert hinted.ok


def test_mount_swings_with_cab():
    m = P.camera_mount
    t0 = mount_transform(m, 0.0)
    np.testing.assert_allclose(t0[:3, 3], [m.x, m.y, m.z])
    # pitch > 0 looks down: the optical (x) axis has a negative z component
    assert t0[2, 0] == pytest.approx(-math.sin(m.pitch))
    t90 = mount_transform(m, math.pi / 2)
    np.testing.assert_allclose(t90[:3, 3], [-m.y, m.x, m.z], atol=1e-12)
    np.testing.assert_allclose(t90[:3, :3] @ t0[:3, :3].T, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)


def test_paths_respect_speed_limits():
    dt = 0.1
    q0 = np.array(P.rest_pose)
    q1 = np.array([1.5, 0.0, 1.0, -0.5])
    path = joint_path(P, q0, q1, dt)
    np.testing.assert_allclose(path[-1], q1)
    steps = np.abs(np.diff(np.vstack([q0, path]), axis=0))
    assert np.all(steps <= np.array(P.max_speed) * dt + 1e-12)
    line = tip_line_path(P, q0, [7.5, 0.0, 0.0], -1.8, dt, tip_speed=0.5)
    assert np.linalg.norm(bucket_tip(P, line[-1]) - [7.5, 0.0, 0.0]) < 1e-6
    steps = np.abs(np.diff(np.vstack([q0, line]), axis=0))
    assert np.all(steps <= np.array(P.max_speed) * dt + 1e-9)
