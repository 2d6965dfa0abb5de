"""Terrain grid, zones and the soil model: digging, carrying, dumping, angle of repose, volume conservation."""

import math

import numpy as np
import pytest

from exact.config import ConfigError, read_yaml, write_yaml
from exact.machine import ExcavatorParams, bucket_tip, params_dir
from exact.machine.motion import joint_path, tip_line_path, tip_path_to
from exact.world import SoilConfig, SoilModel, Terrain, TerrainConfig, Worksite, WorksiteConfig, ZoneBox
from exact.world.worksite import load_worksite_config

P = ExcavatorParams()
DT = 0.1


def dig_dump_cycle(q0: np.ndarray) -> np.ndarray:
    """Scripted joint path: into the dig zone, drag towards the machine, curl, lift, swing left, open, return."""
    segs = []
    q = np.asarray(q0, dtype=np.float64)

    def add(seg):
        nonlocal q
        segs.append(seg)
        q = seg[-1]

    add(tip_path_to(P, q, [7.9, 0.0, 0.8], -1.6, DT))
    add(tip_path_to(P, q, [7.9, 0.0, -0.3], -1.8, DT))
    add(tip_line_path(P, q, [5.9, 0.0, -0.3], -2.3, DT, tip_speed=0.6))
    add(tip_path_to(P, q, [5.9, 0.0, 0.2], -3.0, DT))
    add(tip_path_to(P, q, [5.9, 0.0, 2.6], -3.0, DT))
    add(tip_path_to(P, q, [0.0, 6.5, 2.6], -3.0, DT))
    add(tip_path_to(P, q, [0.0, 6.5, 2.6], 0.0, DT))
    add(np.repeat(q[None, :], 15, axis=0))
    add(joint_path(P, q, np.array(P.rest_pose), DT))
    return np.concatenate(segs)


@pytest.fixture(scope='module')
def cycle_result():
    site = Worksite(P)
    v0 = site.soil.total_volume()
    t0 = site.terrain.volume()
    path = dig_dump_cycle(np.array(P.rest_pose))
    steps = [site.step(q, DT) for q in path]
    return site, v0, t0, steps


def test_yaml_equals_defaults_and_errors_name_the_key(tmp_path):
    assert load_worksite_config() == WorksiteConfig()
    data = read_yaml(params_dir() / 'machine/worksite.yaml')
    data['terrain']['dig_zone']['lenght'] = 3.0
    bad = tmp_path / 'site.yaml'
    write_yaml(bad, data)
    with pytest.raises(ConfigError, match=r'site\.yaml.*terrain\.dig_zone.*lenght'):
        load_worksite_config(bad)
    with pytest.raises(ValueError, match='multiple of cell'):
        TerrainConfig(half_size=12.0, cell=0.07)
    with pytest.raises(ValueError, match='inside the grid'):
        TerrainConfig(dig_zone=ZoneBox(11.5, 0.0, 3.0, 4.0))
    with pytest.raises(ValueError, match='repose_angle'):
        SoilConfig(repose_angle=2.0)


def test_terrain_grid_layers_and_zones():
    t = Terrain()
    assert t.height.shape == (240, 240) and t.height.dtype == np.float64
    assert t.x[0] == pytest.approx(-11.95) and t.x[-1] == pytest.approx(11.95)
    dig = t.zone_mask(t.dig_zone)
    assert dig.sum() == 30 * 40  # 3 m x 4 m of 0.1 m cells
    assert np.all(t.floor <= t.original + 1e-12)
    assert np.all(t.original[dig] - t.floor[dig] > 1.0)  # loose soil to dig
    assert np.allclose(t.original[~dig], t.floor[~dig])  # elsewhere only dumped soil is loose
    assert t.original[dig].mean() > t.original[~dig].mean() + 0.1  # heaped soil in the dig zone
    # the dump zone is to the left (swing +90 deg)
    x0, x1, y0, y1 = t.dump_zone.bounds()
    assert y0 > 3.0 and abs(0.5 * (x0 + x1)) < 1e-9
    assert t.cone_base_z == pytest.approx(t.height_at(t.cone.x, t.cone.y))
    with pytest.raises(ValueError):
        t.original[0, 0] = 1.0  # read-only reference


def test_height_at_is_bilinear():
    t = Terrain(TerrainConfig(ground_roughness=0.0, soil_mound_height=0.0, soil_roughness=0.0))
    xx, yy = np.meshgrid(t.x, t.y)
    t.height[...] = 0.2 * xx - 0.1 * yy + 1.0
    pts = np.random.default_rng(0).uniform(-11.0, 11.0, (100, 2))
    np.testing.assert_allclose(t.height_at(pts[:, 0], pts[:, 1]), 0.2 * pts[:, 0] - 0.1 * pts[:, 1] + 1.0,
                               atol=1e-9)


def test_same_seed_same_terrain():
    a, b, c = Terrain(), Terrain(), Terrain(TerrainConfig(seed=5))
    assert np.array_equal(a.original, b.original)
    assert not np.array_equal(a.original, c.original)


def test_dig_carry_dump_moves_soil_and_conserves_volume(cycle_result):
    site, v0, _, steps = cycle_result
    cut = sum(s.cut for s in steps)
    poured = sum(s.poured for s in steps)
    payload = np.array([s.payload for s in steps])
    assert cut == pytest.approx(P.bucket_capacity)  # dug a full bucket (the drag offers more)
    assert payload.max() == pytest.approx(P.bucket_capacity) and payload.max() <= P.bucket_capacity + 1e-12
    assert poured == pytest.approx(cut) and site.soil.payload == 0.0
    assert site.dumped_volume() > 0.5
    assert site.dug_volume() > 0.5
    assert abs(site.soil.total_volume() - v0) < 1e-9  # exact up to rounding
    assert any(s.pouring for s in steps) and any(s.changed is not None for s in steps)


def test_dumped_pile_settles_to_the_angle_of_repose(cycle_result):
    site, v0, _, _ = cycle_result
    for _ in range(500):
        if not site.soil.settling:
            break
        site.soil.relax()
    assert not site.soil.settling
    t = site.terrain
    lim = math.tan(site.soil.config.repose_angle) * t.cell + 2 * site.soil.config.settle_tolerance
    pile = t.zone_mask(t.dump_zone)
    h = np.where(pile, t.height, np.nan)
    steep = np.nanmax(np.abs(np.diff(h, axis=0)))
    assert steep <= lim
    assert (t.height - t.original)[pile].max() > 0.3  # a real pile, not a film
    assert np.all(t.height >= t.floor - 1e-12)
    assert abs(site.soil.total_volume() - v0) < 1e-9


def test_bucket_in_the_air_changes_nothing():
    site = Worksite(P)
    h0 = site.terrain.height.copy()
    rev = site.terrain.revision
    for q in joint_path(P, np.array(P.rest_pose), np.array([0.5, 0.5, 1.2, 1.5]), DT):
        st = site.step(q, DT)
        assert st.cut == 0.0 and st.poured == 0.0 and st.changed is None
    assert np.array_equal(site.terrain.height, h0) and site.terrain.revision == rev


def test_hard_ground_is_not_dug():
    site = Worksite(P)
    q = np.array(P.rest_pose)
    q[0] = -1.2  # to the right, away from both zones
    path = tip_path_to(P, q, [2.5, -5.5, -0.4], -1.8, DT)
    path = np.concatenate([path, tip_line_path(P, path[-1], [1.5, -4.0, -0.4], -2.2, DT)])
    cut = sum(site.step(qq, DT).cut for qq in path)
    assert bucket_tip(P, path[-1])[2] < -0.3  # the edge really went below the ground
    assert cut == 0.0


def test_full_bucket_cuts_nothing_and_capacity_holds():
    site = Worksite(P)
    site.soil.reset(payload=P.bucket_capacity)
    v0 = site.soil.total_volume()
    q = np.array(P.rest_pose)
    path = tip_path_to(P, q, [7.9, 0.0, -0.3], -1.8, DT)
    path = np.concatenate([path, tip_line_path(P, path[-1], [6.0, 0.0, -0.3], -2.3, DT)])
    assert sum(site.step(qq, DT).cut for qq in path) == 0.0
    assert site.soil.payload == P.bucket_capacity
    assert site.soil.total_volume() == pytest.approx(v0, abs=1e-9)
    with pytest.raises(ValueError, match='payload'):
        site.soil.reset(payload=2.0)


def test_deposited_column_slumps_without_losing_volume():
    t = Terrain(TerrainConfig(ground_roughness=0.0, soil_mound_height=0.0, soil_roughness=0.0))
    soil = SoilModel(t, P)
    i = 100
    t.height[i:i + 5, i:i + 5] += 1.0  # a 0.25 m^3 column of loose soil on hard ground
    soil.reset()
    v0 = soil.total_volume()
    assert soil.settling
    for _ in range(1000):
        if not soil.settling:
            break
        soil.relax()
    assert not soil.settling
    assert soil.total_volume() == pytest.approx(v0, abs=1e-12)
    assert t.height.max() < 0.6 and np.all(t.height >= t.floor - 1e-12)
    assert (t.height > 1e-6).sum() > 25  # it spread


def test_reset_restores_the_site(cycle_result):
    site = Worksite(P)
    site.terrain.height[50, 50] += 1.0
    site.soil.payload = 0.5
    site.reset()
    assert np.array_equal(site.terrain.height, site.terrain.original)
    assert site.soil.payload == 0.0 and not site.soil.settling


def test_step_validates_dt():
    site = Worksite(P)
    with pytest.raises(ValueError, match='dt'):
        site.step(P.rest_pose, -0.1)
