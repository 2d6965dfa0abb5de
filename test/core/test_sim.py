"""The virtual excavator end to end: scripted operators, soil conservation, reproducible bags, Eq. 1 recovery."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from exact.constants import NEUTRAL
from exact.control.servo import JointTracker, ValveMap
from exact.data import bagio, schema
from exact.hydraulics import PAPER_COEFFS, fit_linear, load_plant
from exact.operators.tasks import ScriptedOperator
from exact.sim.episode import run_episode
from exact.sim.excavator import SimConfig, VirtualExcavator
from exact.sim.generate import generate


@pytest.fixture(scope='module')
def sim():
    return VirtualExcavator(SimConfig(resolution=(24, 32), lidar_beams=(32, 256)))


@pytest.mark.parametrize('task', ['reach', 'dig_dump', 'dig_dump_return'])
def test_operator_succeeds(sim, task):
    op = ScriptedOperator(task, sim)
    for seed in (11, 12):
        log = run_episode(task, sim, op, np.random.default_rng(seed), render=False)
        assert log.outcome.success, log.outcome.detail
        assert log.outcome.volume_error < 1e-6
        assert np.all(log.valve >= 0) and np.all(log.valve <= 2 * NEUTRAL)
        if task == 'dig_dump_return':
            assert log.joint_target is not None and log.joint_target.shape == log.joints.shape


def test_dig_dump_return_ends_at_the_sites_return_pose_from_any_start(sim):
    """The return pose is the dig zone's (criteria.return_tip), not the episode's start: two starts far apart
    end at the same place, and ending at the start instead would fail."""
    from exact.machine import kinematics
    from exact.operators.criteria import RETURN_TOLERANCE, evaluate, return_tip

    op = ScriptedOperator('dig_dump_return', sim)
    home = return_tip(sim.terrain)
    ends, starts = [], []
    for seed in (3, 4, 5):
        log = run_episode('dig_dump_return', sim, op, np.random.default_rng(seed), render=False)
        assert log.outcome.success, log.outcome.detail
        ends.append(sim.tip())
        starts.append(kinematics.bucket_tip(sim.machine, log.joints[0]))
        assert np.linalg.norm(ends[-1] - home) <= RETURN_TOLERANCE
    assert max(np.linalg.norm(a - b) for a in starts for b in starts) > 2 * RETURN_TOLERANCE
    far = max(starts, key=lambda s: np.linalg.norm(s - home))
    sim.reset(kinematics.inverse_kinematics(sim.machine, far, -1.6, adjust_pitch=True).q, t0=0.0, seed=0)
    judged = evaluate('dig_dump_return', sim, far, 1)  # standing at the start pose, handed in as start_tip
    assert np.linalg.norm(sim.tip() - far) < 0.05
    assert judged.tip_error > RETURN_TOLERANCE and not judged.success
    np.testing.assert_allclose(judged.tip_error, np.linalg.norm(sim.tip() - home))


def test_soil_conserved_over_dig_dump(sim):
    op = ScriptedOperator('dig_dump', sim)
    log = run_episode('dig_dump', sim, op, np.random.default_rng(5), render=False)
    assert log.payload.max() > 0.5  # it really dug
    assert sim.dumped_volume() >= 0.5  # and really dumped
    assert sim.volume_error() < 0.01  # terrain + payload conserved (to float rounding in fact)
    assert sim.volume_error() < 1e-9


def test_a_dig_tasks_start_does_not_depend_on_the_episode_before(sim):
    """Start i is a function of its seed alone: drawn over the original surface, not over the dig zone the
    previous episode in the process left dug (which made exact generate's data depend on --workers and exact
    eval's starts on the chunking and on the policy's own digging)."""
    from exact.machine import kinematics

    op = ScriptedOperator('dig_dump', sim)
    sim.reset()
    fresh = np.array([op.start_pose(np.random.default_rng(s)) for s in range(6)])
    ter = sim.terrain
    ter.height[ter.zone_mask(ter.dig_zone)] -= 0.4  # the dig zone as a dig episode leaves it
    try:
        tips = np.array([kinematics.bucket_tip(sim.machine, q) for q in fresh])
        dug = ter.height_at(tips[:, 0], tips[:, 1]) - ter.height_at(tips[:, 0], tips[:, 1], ter.original)
        np.testing.assert_allclose(dug, -0.4, atol=1e-9)  # every start hovers over soil the episode before dug
        again = np.array([op.start_pose(np.random.default_rng(s)) for s in range(6)])
    finally:
        sim.reset()
    np.testing.assert_array_equal(again, fresh)


def test_same_seed_same_bag(tmp_path):
    a = generate('reach', 1, tmp_path / 'a', seed=7, resolution=(24, 32), progress=False)
    b = generate('reach', 1, tmp_path / 'b', seed=7, resolution=(24, 32), progress=False)
    c = generate('reach', 1, tmp_path / 'c', seed=8, resolution=(24, 32), progress=False)
    assert a[0].steps == b[0].steps
    ma = list(bagio.iter_messages(a[0].bag))
    mb = list(bagio.iter_messages(b[0].bag))
    assert len(ma) == len(mb) > 100
    for x, y in zip(ma, mb):
        assert (x.topic, x.log_time_ns) == (y.topic, y.log_time_ns)
        if x.topic == schema.JOINT_STATES:
            np.testing.assert_array_equal(x.msg.position, y.msg.position)
        elif x.topic == schema.VALVE_CMD:
            assert bagio.valve_array(x.msg).tolist() == bagio.valve_array(y.msg).tolist()
        elif x.topic == schema.CAMERA_FRONT:
            assert bytes(x.msg.data) == bytes(y.msg.data)
    ep_a, ep_c = bagio.load_episode(a[0].bag), bagio.load_episode(c[0].bag)
    assert len(ep_a) != len(ep_c) or not np.array_equal(ep_a.joints, ep_c.joints)


def test_bag_holds_the_schema(tmp_path):
    r = generate('dig_dump_return', 1, tmp_path / 'd', seed=3, resolution=(24, 32), progress=False,
                 lidar_beams=(32, 256))
    topics = bagio.bag_topics(r[0].bag)
    for t in (schema.JOINT_STATES, schema.VALVE_CMD, schema.JOINT_TARGET, schema.CAMERA_FRONT,
              schema.ELEVATION_DIG, schema.ELEVATION_DUMP, schema.LIDAR_POINTS):
        assert t in topics, t
    n = topics[schema.JOINT_STATES][1]
    assert topics[schema.ELEVATION_DIG][1] == n and topics[schema.LIDAR_POINTS][1] == (n + 9) // 10
    ep = bagio.load_episode(r[0].bag)
    assert ep.images['dig'][0].shape == (24, 32, 3) and ep.images['camera'][0].shape == (24, 32, 3)
    assert ep.unmatched[schema.VALVE_CMD] == 0


def test_linear_fit_recovers_eq1(tmp_path):
    """Least squares of the linear form on bags from paper_linear.yaml gives Eq. 1 within 1 %."""
    valves, qdots = [], []
    for task, seed in (('reach', 1), ('dig_dump', 2), ('reach', 3)):
        r = generate(task, 1, tmp_path / f'{task}{seed}', plant='paper_linear', seed=seed, render=False,
                     progress=False)
        ep = bagio.load_episode(r[0].bag)
        qd = np.diff(ep.joints, axis=0) / 0.1  # velocity caused by command n (explicit Euler)
        valves.append(ep.valve[:-1])
        qdots.append(qd)
    v, qd = np.vstack(valves), np.vstack(qdots)
    moving = np.abs(v - NEUTRAL) > 0  # neutral_hold makes neutral exactly zero: fit the moving samples
    a, b = fit_linear(v, qd, mask=moving)
    for j, name in enumerate(('swing', 'boom', 'stick', 'bucket')):
        a0, b0 = PAPER_COEFFS[name]
        assert abs(a[j] - a0) <= 0.01 * abs(a0), (name, a[j], a0)
        assert abs(b[j] - b0) <= 0.01 * abs(b0), (name, b[j], b0)


def test_joint_tracker_reaches_targets():
    plant = load_plant('realistic')
    tracker = JointTracker(ValveMap.probe(plant))
    q = np.array([0.0, 0.3, 1.5, 1.0])
    target = np.array([0.6, 0.1, 1.9, 0.4])
    plant.reset()
    for _ in range(200):
        q = q + 0.1 * plant.step(tracker.command(target, q), q, 0.0)
    np.testing.assert_allclose(q, target, atol=0.02)


def test_valve_map_inverts_the_plant():
    plant = load_plant('realistic')
    vmap = ValveMap.probe(plant)
    assert np.all(vmap.dead_zone() > 0.1)  # the realistic plant has dead zones of 15-22 %
    want = np.array([0.2, -0.15, 0.3, -0.4])
    cmd = vmap.command(want)
    # one joint at a time, as the map was probed
    got = np.array([plant.copy().predict_velocity(np.tile(np.where(np.arange(4) == j, cmd, NEUTRAL), (30, 1)),
                                                  np.zeros((30, 4)))[-1, j] for j in range(4)])
    np.testing.assert_allclose(got, want, atol=0.02)


def test_generate_cli(tmp_path):
    out = subprocess.run([sys.executable, '-m', 'exact', 'generate', '--task', 'reach', '--episodes', '2',
                          '--out', str(tmp_path / 'g'), '--resolution', '24x32', '--workers', '1'],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert 'reach' in out.stdout and 'paper' in out.stdout and '180.5' in out.stdout
    assert len(bagio.bag_paths(tmp_path / 'g')) == 2
    assert (tmp_path / 'g' / 'generate.json').is_file()
    again = subprocess.run([sys.executable, '-m', 'exact', 'generate', '--task', 'reach', '--episodes', '1',
                            '--out', str(tmp_path / 'g'), '--workers', '1'], capture_output=True, text=True)
    assert again.returncode != 0 and 'overwrite' in again.stderr
