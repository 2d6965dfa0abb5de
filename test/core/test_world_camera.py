"""Front camera rendering: shape, determinism, and that arm pose, cone and soil really show in the image."""

import math

import cv2
import numpy as np
import pytest

from exact.machine import ExcavatorParams, MountPose, forward_kinematics, inverse_kinematics
from exact.world import Camera, CameraConfig, Worksite
from exact.world.worksite import SensorsConfig, load_sensors_config

P = ExcavatorParams()
SMALL = CameraConfig(width=160, height=120)


@pytest.fixture(scope='module')
def site():
    return Worksite(P)


@pytest.fixture(scope='module')
def cam():
    return Camera(P, SMALL)


def orange_mask(img: np.ndarray) -> np.ndarray:
    hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV)  # H in 0..180
    return (hsv[..., 0] >= 5) & (hsv[..., 0] <= 18) & (hsv[..., 1] > 200) & (hsv[..., 2] > 120)


def test_yaml_equals_defaults():
    assert load_sensors_config() == SensorsConfig()
    with pytest.raises(ValueError, match='hfov'):
        CameraConfig(hfov=3.0)


def test_shape_dtype_and_determinism(site, cam):
    q = np.array(P.rest_pose)
    a = cam.render(site.terrain, q)
    assert a.shape == (120, 160, 3) and a.dtype == np.uint8
    assert np.array_equal(a, cam.render(site.terrain, q))
    assert np.array_equal(a, Camera(P, SMALL).render(site.terrain, q))
    # sky at the top (bluish), ground at the bottom (left side: the boom is on the right)
    top, bottom = a[:10, :60].reshape(-1, 3).mean(0), a[-10:, :60].reshape(-1, 3).mean(0)
    assert top[2] > top[0] + 20 and bottom[2] < bottom[0]


def test_full_resolution(site):
    img = Camera(P).render(site.terrain, P.rest_pose)
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert img.std() > 10


def test_arm_pose_changes_pixels_where_the_arm_is(site, cam):
    q_low = inverse_kinematics(P, [7.0, 0.0, 0.3], -1.6).q
    q_high = inverse_kinematics(P, [7.0, 0.0, 2.5], -1.6).q
    a = cam.render(site.terrain, q_low)
    b = cam.render(site.terrain, q_high)
    for q, img, other in ((q_low, a, b), (q_high, b, a)):
        pin = forward_kinematics(P, q)[3]
        px, depth = cam.project(pin[None, :], float(q[0]))
        x, y = np.round(px[0]).astype(int)
        assert depth[0] > 0 and 0 <= x < 160 and 0 <= y < 120
        assert np.abs(img[y, x].astype(int) - other[y, x].astype(int)).sum() > 30
    diff = np.abs(a.astype(int) - b.astype(int)).sum(-1) > 30
    assert 0.01 < diff.mean() < 0.6  # a local change, not the whole frame


def test_cone_visible_when_looking_at_it(site, cam):
    cone = site.terrain.cone
    toward = math.atan2(cone.y, cone.x)
    q = np.array(P.rest_pose)
    q[0] = toward
    img = cam.render(site.terrain, q)
    assert orange_mask(img).sum() >= 5
    px, depth = cam.project(np.array([[cone.x, cone.y, site.terrain.cone_base_z + 0.3]]), toward)
    x, y = np.round(px[0]).astype(int)
    assert orange_mask(img)[max(y - 2, 0):y + 3, max(x - 2, 0):x + 3].any()
    assert orange_mask(cam.render(site.terrain, q, show_cone=False)).sum() == 0
    q[0] = toward + math.pi / 2
    assert orange_mask(cam.render(site.terrain, q)).sum() == 0


def test_dig_zone_soil_looks_different_from_ground(site, cam):
    img = cam.render(site.terrain, [0.0, 0.7, 1.0, 0.5]).astype(int)  # arm up and out of the way
    zone = site.terrain.dig_zone
    soil_px, _ = cam.project(np.array([[zone.center_x, zone.center_y, 0.25]]), 0.0)
    ground_px, _ = cam.project(np.array([[4.0, 3.0, 0.0]]), 0.0)
    (sx, sy), (gx, gy) = np.round(soil_px[0]).astype(int), np.round(ground_px[0]).astype(int)
    soil = img[sy - 1:sy + 2, sx - 1:sx + 2].reshape(-1, 3).mean(0)
    ground = img[gy - 1:gy + 2, gx - 1:gx + 2].reshape(-1, 3).mean(0)
    assert (soil[0] - soil[2]) - (ground[0] - ground[2]) > 15  # browner


def test_dump_pile_changes_the_image():
    site = Worksite(P)
    cam = Camera(P, SMALL)
    q = np.array([math.pi / 2, 0.7, 1.0, 0.5])  # facing the dump zone, arm raised
    before = cam.render(site.terrain, q)
    zone = site.terrain.dump_zone
    site.soil.payload = 1.0
    for _ in range(10):
        site.soil.interact(np.array([0, 6.5, 3.0]), math.pi / 2, 0.0, np.array([zone.center_x, zone.center_y]),
                           0.1)
    assert site.soil.payload == 0.0
    after = cam.render(site.terrain, q)
    pile_px, _ = cam.project(np.array([[zone.center_x, zone.center_y, 0.3]]), q[0])
    x, y = np.round(pile_px[0]).astype(int)
    patch = np.abs(after[y - 3:y + 4, x - 3:x + 4].astype(int) - before[y - 3:y + 4, x - 3:x + 4].astype(int))
    assert patch.sum(-1).mean() > 20


def test_bucket_below_the_surface_is_hidden(site, cam):
    above = inverse_kinematics(P, [7.0, 0.0, 1.5], -1.57).q
    buried = inverse_kinematics(P, [7.0, 0.0, -1.2], -1.57).q
    a = cam.render(site.terrain, above)
    b = cam.render(site.terrain, buried)
    tip = forward_kinematics(P, buried)[4] + np.array([0.0, 0.0, 0.3])  # inside the soil
    px, _ = cam.project(tip[None, :], 0.0)
    x, y = np.round(px[0]).astype(int)
    bucket_color = np.array([150, 120, 40])
    assert np.abs(b[y, x].astype(int) - bucket_color).sum() > 40  # soil colour shows there, not the bucket
    assert not np.array_equal(a, b)


def test_level_mount_skips_the_warp(site):
    m = P.camera_mount
    level = Camera(P, SMALL, mount=MountPose(x=m.x, y=m.y, z=m.z, yaw=m.yaw))
    assert not level.warp
    img = level.render(site.terrain, P.rest_pose)
    assert img.shape == (120, 160, 3)
    # horizon at the middle row for a level camera
    col = img[:, 10].astype(int)
    jump = np.argmax(np.abs(np.diff(col[:, 2] - col[:, 0])))
    assert abs(jump - 60) <= 6
