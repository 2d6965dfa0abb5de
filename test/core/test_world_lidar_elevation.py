"""Simulated LiDAR (points on the terrain, arm returns, seeded noise, frames) and elevation maps of zones."""

import math

import numpy as np
import pytest

from exact.machine import ExcavatorParams, MountPose, forward_kinematics, inverse_kinematics
from exact.world import (
    ElevationMapConfig,
    ElevationMapper,
    Lidar,
    LidarConfig,
    Sensors,
    SensorsConfig,
    Worksite,
    ZoneBox,
    elevation_grid,
    fill_holes,
    render_elevation,
    transform_points,
)

P = ExcavatorParams()
SMALL_LIDAR = LidarConfig(channels=32, azimuth_samples=256)


@pytest.fixture(scope='module')
def site():
    return Worksite(P)


def test_points_lie_on_the_terrain(site):
    lidar = Lidar(P, LidarConfig(range_noise=0.0))
    scan = lidar.scan(site.terrain, P.rest_pose, show_arm=False, show_cone=False)
    assert scan.points.dtype == np.float32 and scan.points.shape[1] == 3 and len(scan.points) > 10000
    w = scan.world_points()
    err = w[:, 2] - site.terrain.height_at(w[:, 0], w[:, 1])
    assert np.abs(err).max() < 0.02
    # the dig zone is well covered
    assert site.terrain.dig_zone.contains(w[:, 0], w[:, 1]).sum() > 1000
    assert scan.ring.min() >= 0 and scan.ring.max() < 128


def test_lidar_frame_and_transform(site):
    lidar = Lidar(P, SMALL_LIDAR)
    q = np.array(P.rest_pose)
    q[0] = 1.0
    scan = lidar.scan(site.terrain, q, show_arm=False)
    t = scan.world_T_lidar
    m = P.lidar_mount
    np.testing.assert_allclose(t[:3, 3], [m.x * math.cos(1.0) - m.y * math.sin(1.0),
                                         m.x * math.sin(1.0) + m.y * math.cos(1.0), m.z], atol=1e-12)
    np.testing.assert_allclose(transform_points(t, scan.points), scan.world_points(), atol=1e-4)
    r = np.linalg.norm(scan.points, axis=1)
    assert r.min() >= lidar.config.min_range - 0.1 and r.max() <= lidar.config.max_range
    with pytest.raises(ValueError, match='level'):
        Lidar(P, mount=MountPose(x=0.0, y=0.0, z=3.0, pitch=0.2))


def test_arm_and_cone_return_points(site):
    lidar = Lidar(P, LidarConfig(range_noise=0.0))
    q = inverse_kinematics(P, [6.0, 0.0, 2.5], -1.6).q
    with_arm = lidar.scan(site.terrain, q).world_points()
    without = lidar.scan(site.terrain, q, show_arm=False).world_points()
    pin = forward_kinematics(P, q)[3]
    near_pin = np.linalg.norm(with_arm - pin, axis=1) < 1.0
    assert near_pin.sum() > 20 and (np.linalg.norm(without - pin, axis=1) < 1.0).sum() == 0
    # the cone, seen with the cab swung right so that the boom does not shadow it
    cone = site.terrain.cone
    pts = lidar.scan(site.terrain, [-1.2, 0.7, 1.0, 0.5]).world_points()
    on_cone = (np.hypot(pts[:, 0] - cone.x, pts[:, 1] - cone.y) < cone.base_radius + 0.01) & (
        pts[:, 2] > site.terrain.cone_base_z + 0.1)
    assert on_cone.sum() > 10
    # at swing 0 the boom shadows the cone; without the arm the LiDAR sees it
    near_cone = (np.hypot(without[:, 0] - cone.x, without[:, 1] - cone.y) < cone.base_radius + 0.01) & (
        without[:, 2] > site.terrain.cone_base_z + 0.1)
    assert near_cone.sum() > 10


def test_seeded_noise(site):
    cfg = LidarConfig(channels=32, azimuth_samples=256, range_noise=0.05, dropout=0.1, seed=3)
    a = Lidar(P, cfg).scan(site.terrain, P.rest_pose)
    b = Lidar(P, cfg).scan(site.terrain, P.rest_pose)
    c = Lidar(P, LidarConfig(channels=32, azimuth_samples=256, range_noise=0.05, dropout=0.1, seed=4)).scan(
        site.terrain, P.rest_pose)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.ring, b.ring)
    assert len(a.points) != len(c.points) or not np.array_equal(a.points, c.points)
    lidar = Lidar(P, cfg)
    first = lidar.scan(site.terrain, P.rest_pose)
    second = lidar.scan(site.terrain, P.rest_pose)
    assert not np.array_equal(first.points[:100], second.points[:100])  # the generator advances
    lidar.reset()
    assert np.array_equal(lidar.scan(site.terrain, P.rest_pose).points, first.points)


def test_elevation_grid_of_known_points():
    zone = ZoneBox(5.0, 1.0, 2.0, 4.0)  # u along x, v along y; 0.5 m cells -> 4 x 8
    pts = np.array([
        [5.9, 2.9, 1.0],  # +u, +v corner -> row 0, col 0
        [5.9, 2.9, 3.0],
        [4.1, -0.9, -2.0],  # -u, -v corner -> row 3, col 7
        [5.2, 1.2, 0.5],  # row 1, col 3
        [9.0, 1.0, 7.0],  # outside
        [np.nan, 1.0, 0.0],  # non-finite: skipped
    ], dtype=np.float32)
    g = elevation_grid(pts, zone, 0.5, 'max')
    assert g.heights.shape == (4, 8) and g.heights.dtype == np.float32
    assert g.heights[0, 0] == 3.0 and g.heights[3, 7] == -2.0 and g.heights[1, 3] == 0.5
    assert np.isnan(g.heights).sum() == 32 - 3 and g.counts.sum() == 4
    assert elevation_grid(pts, zone, 0.5, 'mean').heights[0, 0] == 2.0
    assert elevation_grid(pts, zone, 0.5, 'min').heights[0, 0] == 1.0
    x, y = g.cell_centers()
    assert x[0, 0] == pytest.approx(5.75) and y[0, 0] == pytest.approx(2.75)
    with pytest.raises(ValueError, match='reduce'):
        elevation_grid(pts, zone, 0.5, 'median')
    with pytest.raises(ValueError, match=r'\(N, 3\)'):
        elevation_grid(pts[:, :2], zone, 0.5)


def test_rotated_zone_layout():
    zone = ZoneBox(0.0, 6.5, 3.0, 4.0, math.pi / 2)  # u points along +y (away from the machine)
    far_left = np.array([[1.9, 7.9, 1.0]])  # +u (far) and +v (world -x is -v, so +x is... ) check below
    u, v = zone.to_local(far_left[:, 0], far_left[:, 1])
    assert u[0] == pytest.approx(1.4) and v[0] == pytest.approx(-1.9)
    g = elevation_grid(far_left, zone, 0.1)
    i, j = np.argwhere(~np.isnan(g.heights))[0]
    assert i == 0 and j == g.heights.shape[1] - 1  # top row, right column


def test_render_shape_colours_and_empty():
    cfg = ElevationMapConfig(image_width=64, image_height=48, z_min=0.0, z_max=1.0, interpolation='nearest',
                             empty_color=(255, 0, 255))
    h = np.array([[0.0, 1.0], [np.nan, 0.5]], dtype=np.float32)
    img = render_elevation(h, cfg)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8
    assert tuple(img[0, 0]) == (0, 0, 128)  # jet: dark blue at z_min (RGB)
    assert tuple(img[0, -1]) == (128, 0, 0)  # dark red at z_max
    assert tuple(img[-1, 0]) == (255, 0, 255)  # empty
    assert img[-1, -1, 1] > 200  # greenish mid
    with pytest.raises(ValueError, match='colormap'):
        ElevationMapConfig(colormap='nope')


def test_fill_holes():
    h = np.full((5, 5), np.nan, dtype=np.float32)
    h[2, 2] = 1.0
    one = fill_holes(h, 1)
    assert np.isnan(one).sum() == 25 - 9 and np.nanmax(one) == 1.0
    assert not np.isnan(fill_holes(h, 2)).any()


def test_mapper_on_simulated_scan(site):
    lidar = Lidar(P)
    scan = lidar.scan(site.terrain, [0.0, 0.7, 1.0, 0.5])  # arm raised
    mapper = ElevationMapper(site.zones)
    grids = mapper.grids(scan.world_points())
    dig = grids['dig']
    assert dig.heights.shape == (30, 40)
    assert np.isnan(dig.heights).mean() < 0.06  # the raised arm still shadows a little
    x, y = dig.cell_centers()
    ok = ~np.isnan(dig.heights)
    truth = site.terrain.height_at(x[ok], y[ok])
    assert np.median(np.abs(dig.heights[ok] - truth)) < 0.05
    imgs = mapper.images(scan.world_points())
    for name in ('dig', 'dump'):
        assert imgs[name].shape == (480, 640, 3) and imgs[name].dtype == np.uint8
    assert not np.array_equal(imgs['dig'], imgs['dump'])  # heaped soil vs flat ground
    with pytest.raises(ValueError):
        ElevationMapper({})


def test_sensors_observe():
    site = Worksite(P)
    cfg = SensorsConfig()
    small = SensorsConfig(camera=type(cfg.camera)(width=160, height=120), lidar=SMALL_LIDAR,
                          elevation=ElevationMapConfig(image_width=160, image_height=120))
    obs = Sensors(P, site, small).observe(P.rest_pose)
    assert obs.camera.shape == (120, 160, 3)
    assert set(obs.elevation) == {'dig', 'dump'} and obs.elevation['dig'].shape == (120, 160, 3)
    assert len(obs.lidar.points) > 1000
