"""Valve decoding for another machine (exact.policy.decoding): the same joint speeds as on the training plant,
through the Normalizer, a PolicyRunner, load_policy and exact eval's rows; bad input named."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch
import yaml

from exact.constants import NEUTRAL
from exact.control.servo import ValveMap
from exact.hydraulics import load_plant, plant_path
from exact.policy.checkpoint import save_checkpoint
from exact.policy.config import PolicyConfig
from exact.policy.decoding import PROBE_FRACTIONS, adapt_runner, machine_decoding, valve_only
from exact.policy.export import load_policy
from exact.policy.model.act import build_act
from exact.policy.normalize import Normalizer, effective_lever, valve_counts

torch.set_num_threads(1)
DZ = np.array([0.22, 0.15, 0.18, 0.20])  # cpu.yaml's valve_dead_zone (the realistic plant's)
SMALL = dict(image_height=32, image_width=48, chunk_size=5, hidden_dim=32, num_heads=4, ff_dim=64, encoder_layers=1,
             decoder_layers=1, cvae_encoder_layers=1, backbone_base_width=8, norm_groups=4,
             backbone_blocks=(1, 1, 1, 1), dropout=0.0, valve_dead_zone=tuple(DZ), inference_autocast='none')


@pytest.fixture(scope='module')
def worn():
    return machine_decoding('worn', dead_zone=DZ, margin=0.0)


def _speed(vm: ValveMap, counts: np.ndarray) -> np.ndarray:
    """Steady speed (N, 4) of commands (N, 4) on a probed valve map."""
    f = (counts - NEUTRAL) / NEUTRAL
    out = np.zeros_like(f)
    for j in range(4):
        pos = np.interp(np.abs(f[:, j]), vm.fractions, vm.speed_pos[j])
        neg = np.interp(np.abs(f[:, j]), vm.fractions, vm.speed_neg[j])
        out[:, j] = np.where(f[:, j] > 0, pos, np.where(f[:, j] < 0, neg, 0.0))
    return out


def _levers() -> np.ndarray:
    u = np.concatenate([np.linspace(-1, -0.002, 200), [0.0], np.linspace(0.002, 1, 200)])
    return valve_counts(np.repeat(u[:, None], 4, axis=1), DZ)


def test_on_the_training_plant_itself_the_decoding_keeps_the_commands():
    same = machine_decoding('realistic', dead_zone=DZ, margin=0.0)
    c = _levers()
    vm = ValveMap.probe(load_plant('realistic'), fractions=PROBE_FRACTIONS)
    assert np.allclose(_speed(vm, same(c)), _speed(vm, c), atol=1e-2)  # within one probe step (0.005) of the edge
    pos, neg = np.abs(np.stack(vm.full_speed()))
    top = np.where(c > NEUTRAL, pos, neg)
    moving = np.abs(_speed(vm, c)) < 0.97 * top  # below saturation: the same counts
    assert np.max(np.abs(same(c) - c)[moving]) < 60
    assert np.all(same(np.full((1, 4), float(NEUTRAL))) == NEUTRAL)


def test_on_the_worn_machine_it_gives_the_training_speeds_and_crosses_the_wider_dead_zones(worn):
    c = _levers()
    train = ValveMap.probe(load_plant('realistic'), fractions=PROBE_FRACTIONS)
    mach = ValveMap.probe(load_plant('worn'), fractions=PROBE_FRACTIONS)
    want, raw, adapted = _speed(train, c), _speed(mach, c), _speed(mach, worn(c))
    top = np.abs(np.stack(mach.full_speed())).min(axis=0)
    reachable = np.abs(want) < 0.97 * top
    assert np.max(np.abs(adapted - want)[reachable]) < 1e-2
    assert np.max(np.abs(raw - want)[reachable]) > 0.05  # undecoded, the worn machine is measurably off
    small = (np.abs(effective_lever(c, DZ)) > 0) & (np.abs(effective_lever(c, DZ)) < 0.05)
    assert np.all(raw[small] == 0.0)  # the policy's small commands lie inside the worn dead zones ...
    assert np.all(np.abs(adapted[small]) > 0.0)  # ... and move the joints once decoded for the machine
    # the real machine's edges 0.5 point wider than its model's: only the margin keeps the small commands moving
    wider = load_plant('worn')
    wider.set_params(wider.get_params(['dead_zone.*.width']) + 0.005, ['dead_zone.*.width'])
    real = ValveMap.probe(wider, fractions=PROBE_FRACTIONS)
    with_margin = machine_decoding('worn', dead_zone=DZ)
    assert np.any(_speed(real, worn(c))[small] == 0.0)
    assert np.all(np.abs(_speed(real, with_margin(c))[small]) > 0.0)
    s = worn.summary()
    assert s['machine_dead_zone']['boom'] == pytest.approx(0.20, abs=0.01)
    assert s['training_dead_zone']['boom'] == pytest.approx(0.15, abs=0.01)


def test_the_normalizer_decodes_through_it_in_numpy_and_torch_and_stores_nothing_of_it(worn):
    rng = np.random.default_rng(0)
    norm = Normalizer.fit([rng.normal(size=(30, 4))], [NEUTRAL + 3000 * rng.normal(size=(30, 4))], DZ)
    u = np.array([[0.02, -0.3, 0.6, -0.01]])
    plain = norm.decode_action(u)
    adapted = Normalizer(**{k: getattr(norm, k) for k in ('state_mean', 'state_std', 'action_mean', 'action_std',
                                                           'action_dead_zone')}, valve_decoder=worn)
    assert np.allclose(adapted.decode_action(u), worn(plain))
    assert np.allclose(adapted.decode_action(torch.tensor(u)).numpy(), worn(plain))
    assert adapted.to_dict() == norm.to_dict()


def test_load_policy_and_runners_decode_for_the_machine_model(tmp_path, worn):
    torch.manual_seed(0)
    cfg = PolicyConfig(**SMALL)
    rng = np.random.default_rng(1)
    norm = Normalizer.fit([rng.normal(size=(40, 4))], [NEUTRAL + 3000 * rng.normal(size=(40, 4))], DZ)
    path = save_checkpoint(tmp_path / 'run' / 'checkpoint.pt', build_act(cfg), norm, extra={'task': 'reach'})
    frames = {'camera': rng.integers(0, 256, (32, 48, 3), dtype=np.uint8)}
    joints = np.array([0.1, 0.3, -1.2, -0.8])
    plain = load_policy(tmp_path / 'run')
    fitted = tmp_path / 'fitted.yaml'
    shutil.copy(plant_path('worn'), fitted)  # as exact model fit would write it
    adapted = load_policy(tmp_path / 'run', machine_model=str(fitted))
    a0, chunk0 = plain.step(joints, frames)
    a1, chunk1 = adapted.step(joints, frames)
    dec = machine_decoding(fitted)
    assert np.allclose(a1, dec(a0[None])[0]) and np.allclose(chunk1, dec(chunk0))
    assert not np.allclose(a0, a1)
    with pytest.raises(FileNotFoundError, match='machine_model'):
        load_policy(path, machine_model=str(tmp_path / 'missing.yaml'))
    with pytest.raises(ValueError, match='training plant'):
        machine_decoding('worn', training_plant='paper_linear', dead_zone=DZ)
    joint_runner = load_policy(path)
    object.__setattr__(joint_runner, 'config', PolicyConfig(**{**SMALL, 'valve_dead_zone': None,
                                                               'action_mode': 'joint'}))
    with pytest.raises(ValueError, match='only valve policies'):
        adapt_runner(joint_runner, worn)


def test_exact_eval_decodes_every_valve_row_for_the_machine_model(tmp_path):
    from exact.policy.eval.evaluate import evaluate

    torch.manual_seed(0)
    rng = np.random.default_rng(2)
    norm = Normalizer.fit([rng.normal(size=(40, 4))], [NEUTRAL + 3000 * rng.normal(size=(40, 4))], DZ)
    save_checkpoint(tmp_path / 'run' / 'checkpoint.pt', build_act(PolicyConfig(**SMALL)), norm,
                    extra={'task': 'reach'})
    plain = evaluate(tmp_path / 'run', 'bags/reach', out_dir=tmp_path / 'a', episodes=0, report=False, threads=1)
    adapted = evaluate(tmp_path / 'run', 'bags/reach', out_dir=tmp_path / 'b', episodes=0, report=False, threads=1,
                       machine_model=plant_path('worn'))
    assert plain['machine_decoding'] is None
    assert adapted['machine_decoding']['machine_dead_zone']['bucket'] == pytest.approx(0.25, abs=0.01)
    l1 = [m['offline']['act']['action_l1_normalised'] for m in (plain, adapted)]
    assert l1[0] != pytest.approx(l1[1])  # the same model, other valve commands


def _leak_plant(tmp_path, boom: float = -0.004, stick: float = -0.003):
    """The realistic plant plus the library's own `leak` (what the pretest's fit finds on leaky_boom)."""
    spec = yaml.safe_load(plant_path('realistic').read_text())
    at = next(i for i, e in enumerate(spec['effects']) if e.get('type') == 'noise')  # before the measurement stage
    spec['effects'].insert(at, {'type': 'leak', 'joints': {'boom': {'drift': boom}, 'stick': {'drift': stick}}})
    path = tmp_path / f'leak_{boom}_{stick}.yaml'
    path.write_text(yaml.safe_dump(spec))
    return path


def test_a_cylinder_leak_is_not_read_as_the_valve(tmp_path):
    # leaky_boom is the realistic plant plus a constant drift on boom and stick (also at neutral): its valves are
    # the realistic plant's, so without the hold the decoding for it must keep the commands, as for the training
    # plant itself
    home = machine_decoding('realistic', dead_zone=DZ)
    for machine in ('leaky_boom', _leak_plant(tmp_path)):
        leaky = machine_decoding(machine, dead_zone=DZ, hold_drift=False)
        np.testing.assert_allclose(leaky.machine_dead_zone, home.machine_dead_zone, atol=1e-12)
        np.testing.assert_allclose(leaky.table_pos, home.table_pos, atol=1e-6)
        np.testing.assert_allclose(leaky.table_neg, home.table_neg, atol=1e-6)
        assert np.all(leaky.hold == NEUTRAL) and np.all(leaky.drift == 0.0)
        counts = NEUTRAL + np.array([[1900.0, -1400.0, 1600.0, -1800.0], [-2500.0, 1300.0, -1550.0, 1700.0]])
        np.testing.assert_allclose(leaky(counts), home(counts), atol=1e-6)  # just past the dead zones: moving
        assert np.all(np.abs(leaky(counts) - NEUTRAL) > np.abs(counts - NEUTRAL))  # the margin past the edge
        # with the hold (the default) the same dead zones: the drift is not read as the valve either
        held = machine_decoding(machine, dead_zone=DZ)
        np.testing.assert_allclose(held.machine_dead_zone, home.machine_dead_zone, atol=1e-12)


def _steady(model, counts: np.ndarray, steps: int = 60) -> np.ndarray:
    """True steady joint speed (4,) of constant valve counts (4,) on ``model``."""
    m = model.copy()
    return m.predict_velocity(np.tile(counts, (steps, 1)), np.zeros((steps, 4)), 0.0)[-1]


def test_the_decoding_holds_a_leaking_joint_where_the_policy_means_no_motion(tmp_path):
    machine = load_plant('leaky_boom')  # the plugin: boom -0.004, stick -0.003 rad/s at neutral
    assert np.allclose(_steady(machine, np.full(4, float(NEUTRAL))), [0.0, -0.004, -0.003, 0.0], atol=1e-9)
    for spec in ('leaky_boom', _leak_plant(tmp_path, -0.0039, -0.0032)):  # the truth, a fit a little off
        dec = machine_decoding(spec, dead_zone=DZ)
        net = _steady(machine, dec(np.full((1, 4), float(NEUTRAL)))[0])
        assert np.all(np.abs(net) < 3.5e-4), net  # the drift cancelled to under a tenth (fit off by up to 0.0002)
        assert dec.hold[0] == NEUTRAL and dec.hold[3] == NEUTRAL  # joints without a drift stay at neutral
        assert dec.hold[1] > NEUTRAL + 0.15 * NEUTRAL and dec.hold[2] < NEUTRAL - 0.18 * NEUTRAL  # past the edges
        # inside the training dead zone the policy means no motion: the hold too
        inside = NEUTRAL + np.array([[0.0, 0.1, -0.1, 0.0]]) * NEUTRAL
        np.testing.assert_allclose(dec(inside)[0], dec.hold, atol=1e-9)
        s = dec.summary()
        assert s['drift_rad_s']['boom'] == pytest.approx(dec.drift[1], abs=1e-5)
        assert s['hold_counts']['swing'] == NEUTRAL
    # moving commands: the machine's speed (valve + drift) is the training plant's speed for the same counts
    dec = machine_decoding('leaky_boom', dead_zone=DZ, margin=0.0)
    home = load_plant('realistic')
    for counts in (NEUTRAL + np.array([0.0, 3000.0, -4000.0, 0.0]), NEUTRAL + np.array([0.0, -3000.0, 4000.0, 0.0])):
        np.testing.assert_allclose(_steady(machine, dec(counts[None])[0])[1:3], _steady(home, counts)[1:3], atol=2e-3)


def test_without_a_drift_the_hold_changes_nothing():
    for machine in ('worn', 'new', 'cold', 'heavy_bucket'):
        held, plain = machine_decoding(machine, dead_zone=DZ), machine_decoding(machine, dead_zone=DZ, hold_drift=False)
        assert np.all(held.hold == NEUTRAL) and np.all(held.drift == 0.0)
        assert np.array_equal(held.table_pos, plain.table_pos) and np.array_equal(held.table_neg, plain.table_neg)


def test_a_drift_too_fast_to_hold_is_refused_naming_the_model_and_joint(tmp_path):
    fast = _leak_plant(tmp_path, -0.02, -0.003)
    with pytest.raises(ValueError, match=r'leak_-0.02_-0.003.yaml.*boom -0.0200'):
        machine_decoding(fast, dead_zone=DZ)
    assert np.all(machine_decoding(fast, dead_zone=DZ, hold_drift=False).hold == NEUTRAL)  # left to the policy


def test_valve_only_needs_a_map_probed_from_neutral():
    vm = ValveMap.probe(load_plant('realistic'), fractions=np.linspace(0.1, 1.0, 10))
    with pytest.raises(ValueError, match='probed from neutral'):
        valve_only(vm)
