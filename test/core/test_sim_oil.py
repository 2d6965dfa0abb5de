"""The virtual excavator's oil temperature (issue 14): warm-up with work, cool-down to the thermostat, and a warm
machine held exactly at 50 degC, where the realistic plant moves exactly as without the oil effect."""

import numpy as np
import pytest

from exact.hydraulics import load_plant, model_from_dict
from exact.sim.excavator import SimConfig, VirtualExcavator
from exact.sim.oil import OilConfig, OilTemperatureModel

WORK = np.array([0.3, 0.15, 0.2, 0.3])  # joint speeds of hard digging [rad/s]: 303 L/min, 30 kW of heat


def run(model: OilTemperatureModel, qdot, seconds: float, dt: float = 0.1) -> np.ndarray:
    return np.array([model.step(qdot, dt) for _ in range(int(round(seconds / dt)))])


def test_a_warm_machine_stays_exactly_at_the_thermostat():
    m = OilTemperatureModel()
    for qdot in (np.zeros(4), WORK, 3 * WORK):
        assert set(run(m, qdot, 120.0).tolist()) == {50.0}


def test_cold_start_warms_up_faster_with_more_work_and_stops_at_the_thermostat():
    idle, busy = OilTemperatureModel(), OilTemperatureModel()
    idle.reset(15.0)
    busy.reset(15.0)
    t_idle, t_busy = run(idle, np.zeros(4), 600.0), run(busy, WORK, 600.0)
    assert np.all(np.diff(t_busy) > 0) and np.all(np.diff(t_idle) > 0)  # a running machine warms even at idle
    assert t_busy[-1] - 15.0 > 5 * (t_idle[-1] - 15.0)
    assert 20.0 < t_busy[-1] < 50.0  # ten minutes of hard work: warmer, not yet at operating temperature
    long = run(busy, WORK, 3600.0)
    assert long[-1] == 50.0 and np.all(np.diff(long) >= 0)


def test_overheated_oil_cools_down_and_a_small_cooler_lets_it_rise_under_heavy_work():
    m = OilTemperatureModel()
    m.reset(80.0)
    t = run(m, np.zeros(4), 1200.0)
    assert np.all(np.diff(t) <= 0) and t[-1] == 50.0
    small = OilTemperatureModel(OilConfig(cooler_kw=20.0))
    hot = run(small, WORK, 1200.0)
    assert hot[-1] > 55.0
    cool = run(small, np.zeros(4), 3600.0)
    assert cool[-1] == 50.0


def test_config_is_checked():
    with pytest.raises(ValueError, match='heat_capacity_kj_per_k'):
        OilConfig(heat_capacity_kj_per_k=0.0)
    with pytest.raises(ValueError, match='start_c'):
        OilConfig(start_c=300.0)
    with pytest.raises(ValueError, match='outside'):
        OilTemperatureModel().reset(-100.0)


def test_the_realistic_plant_in_the_simulator_is_unchanged_when_warm_and_slower_when_cold():
    sim = VirtualExcavator(SimConfig(resolution=(8, 8)))
    d = load_plant('realistic').to_dict()
    d['effects'] = [e for e in d['effects'] if e.get('type') != 'oil_temperature']
    without = model_from_dict(d)
    rng = np.random.default_rng(5)
    valves = np.rint(np.repeat(rng.uniform(1000, 15380, (30, 4)), 8, axis=0))
    q = sim.q.copy()
    for v in valves:
        info = sim.step(v)
        expected = without.step(v, q, 0.0)
        q = np.clip(q + 0.1 * expected, sim.qmin, sim.qmax)
        np.testing.assert_array_equal(sim.q, q)
        assert sim.oil_temperature == 50.0 and info.qdot.shape == (4,)
    cold = VirtualExcavator(SimConfig(resolution=(8, 8)))
    warm = VirtualExcavator(SimConfig(resolution=(8, 8)))
    cold.reset(oil_temperature=15.0)
    warm.reset()
    for _ in range(15):  # (clear of the joint limits)
        cold.step([11000.0, 10500.0, 6000.0, 10500.0])
        warm.step([11000.0, 10500.0, 6000.0, 10500.0])
    moved_cold, moved_warm = np.abs(cold.q - cold.machine.rest_pose), np.abs(warm.q - warm.machine.rest_pose)
    assert np.all(moved_cold < 0.85 * moved_warm) and 15.0 < cold.oil_temperature < 16.0
