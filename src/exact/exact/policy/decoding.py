"""Valve decoding for the machine at hand: the policy's valve commands re-mapped through a fitted valve model.

A valve policy learns its actions on the plant that recorded the demonstrations (the training plant,
``realistic``) and decodes them with that plant's dead zones (``valve_dead_zone`` of its config,
``exact.policy.normalize.valve_counts``). On another machine the same counts give other speeds: a worn machine's
wider dead zones swallow the small commands of the final approach, a stronger one overshoots. ``MachineDecoding``
adapts the decoding without retraining: each command the policy would send to the training plant is replaced by
the command that gives the same steady joint speed on the machine,

    counts (training plant) -> steady speed v on the training plant -> counts giving v on the machine,

both speed curves measured by ``exact.control.servo.ValveMap.probe`` (one joint at a time, constant command, no
payload) on the training plant and on the machine's fitted model (``exact model fit``). This is the dead-zone
inverse with the machine's dead zones and a speed scaling per joint, direction and lever position in one map; a
speed beyond the machine's top speed gives full command, and the smallest commands land ``DEAD_ZONE_MARGIN`` past
the fitted dead-zone edge (an edge fitted a little too narrow would swallow them). Delays and lags are not
compensated (a static map cannot); the pretest (``exact.policy.pretest``) shows what they cost. A cylinder
leak is: both maps are the valve's own, the steady speed at neutral (a leak's drift) subtracted (:func:`valve_only`),
and each command asks the machine's valve for the training plant's speed less the machine's drift, so where the
policy means "no motion" the machine gets ``hold``, the command just past the dead-zone edge that cancels the drift
(``hold_drift=False``: neutral, the drift left to the policy's loop; a drift over ``MAX_DRIFT`` is refused).

    dec = machine_decoding('fitted.yaml')            # training plant: realistic
    runner = adapt_runner(load_policy('runs/ship/export'), dec)

The decoding is a table per joint and direction over the training command's lever fraction (``GRID`` points),
read by linear interpolation: a step costs microseconds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exact.constants import JOINT_NAMES, N_JOINTS, NEUTRAL, VALVE_MAX, VALVE_MIN
from exact.control.servo import ValveMap
from exact.hydraulics import ValveModel, load_model, plant_path

#: Plant the shipped policies were trained on (every demonstration so far).
TRAINING_PLANT = 'realistic'
#: Lever fractions at which the valve maps are probed (0.005 steps: the dead-zone edge to half a point).
PROBE_FRACTIONS = np.linspace(0.0, 1.0, 201)
#: Lever-fraction grid of the decoding table.
GRID = np.linspace(0.0, 1.0, 1001)
#: Speed below which a joint counts as not moving [rad/s].
STILL = 1e-6
#: How far past the machine model's dead-zone edge the smallest command lands [fraction of full command], fading to
#: 0 at full command: a fitted edge is uncertain by a few tenths of a point, and a command just inside the real
#: dead zone does nothing (measured: the ``new`` stand-in's boom edge fitted at 0.1066 for 0.11 and, without a
#: margin, the decoded policy stalled 0.3-0.4 m short of the cone in 10 of 10 starts).
DEAD_ZONE_MARGIN = 0.01
#: Largest steady drift at neutral [rad/s] the decoding holds against (twice the 0.005 rad/s the closed loop counts
#: as standing still; ``leaky_boom`` drifts 0.004): a faster one is a machine to repair, not to decode for.
MAX_DRIFT = 0.01


def load_valve_model(spec: str | Path | ValveModel, what: str = 'machine_model') -> tuple[ValveModel, str]:
    """A model YAML path or a shipped plant name -> (model, its path); a missing file is an error naming it."""
    if isinstance(spec, ValveModel):
        return spec, spec.name
    p = Path(spec)
    try:
        path = p if p.is_file() else plant_path(str(spec))
    except FileNotFoundError as exc:
        raise FileNotFoundError(f'{what}: {exc}') from exc
    return load_model(path), str(path)


@dataclass(frozen=True)
class MachineDecoding:
    """Training-plant valve counts -> machine valve counts giving the same steady joint speed.

    Attributes:
        machine: Name/path of the machine's valve model.
        training: Name/path of the training plant.
        table_pos, table_neg: (4, G) machine counts for training lever fractions ``GRID`` above / below neutral.
        training_dead_zone, machine_dead_zone: (4,) lever fraction where each joint starts to move (probed).
        training_speed, machine_speed: (2, 4) |steady speed| at full command above / below neutral [rad/s].
        drift: (4,) the machine's steady speed at neutral less the training plant's [rad/s] (a leak; 0 without).
        hold: (4,) machine counts for the policy's "no motion" (neutral, or the command cancelling ``drift``).
    """

    machine: str
    training: str
    table_pos: np.ndarray
    table_neg: np.ndarray
    training_dead_zone: np.ndarray
    machine_dead_zone: np.ndarray
    training_speed: np.ndarray
    machine_speed: np.ndarray
    drift: np.ndarray
    hold: np.ndarray

    def __call__(self, counts: np.ndarray) -> np.ndarray:
        """Valve counts (..., 4) meant for the training plant -> counts for the machine (same shape)."""
        c = np.asarray(counts, dtype=np.float64)
        if c.shape[-1:] != (N_JOINTS,):
            raise ValueError(f'MachineDecoding: expected valve counts (..., {N_JOINTS}), got shape {c.shape}')
        f = (np.clip(c, VALVE_MIN, VALVE_MAX) - NEUTRAL) / NEUTRAL
        out = np.empty_like(f)
        for j in range(N_JOINTS):
            mag = np.abs(f[..., j])
            pos = np.interp(mag, GRID, self.table_pos[j])
            neg = np.interp(mag, GRID, self.table_neg[j])
            out[..., j] = np.where(f[..., j] > 0, pos, np.where(f[..., j] < 0, neg, float(self.hold[j])))
        return out

    def summary(self) -> dict[str, Any]:
        """Plain data for reports: the two plants, their dead zones and top speeds per joint."""
        def per_joint(a: np.ndarray) -> dict[str, float]:
            return {n: round(float(v), 4) for n, v in zip(JOINT_NAMES, a)}

        return {'machine_model': self.machine, 'training_plant': self.training,
                'training_dead_zone': per_joint(self.training_dead_zone),
                'machine_dead_zone': per_joint(self.machine_dead_zone),
                'training_top_speed_rad_s': {'above_neutral': per_joint(self.training_speed[0]),
                                             'below_neutral': per_joint(self.training_speed[1])},
                'machine_top_speed_rad_s': {'above_neutral': per_joint(self.machine_speed[0]),
                                            'below_neutral': per_joint(self.machine_speed[1])},
                'drift_rad_s': {n: round(float(v), 5) for n, v in zip(JOINT_NAMES, self.drift)},
                'hold_counts': {n: round(float(v), 1) for n, v in zip(JOINT_NAMES, self.hold)}}


def _inverse(table: np.ndarray, fractions: np.ndarray, speed: np.ndarray, margin: float) -> np.ndarray:
    """Lever fractions at which a probed direction (F,) reaches |speed| (G,): the first fraction along its monotone
    envelope (never below the first probed fraction that moves), plus ``margin`` fading from the dead-zone edge to
    0 at full command; 1 (full) beyond its top speed, 0 for no speed."""
    env = np.maximum.accumulate(np.abs(table))
    start = int(np.argmax(env > STILL))
    env, fr = env[start:], fractions[start:]
    keep = np.concatenate([[True], np.diff(env) > 0])  # strictly increasing for interp (the saturated top dropped)
    f = np.interp(speed, env[keep], fr[keep])
    f = np.minimum(f + margin * np.clip((1.0 - f) / max(1.0 - fr[0], 1e-9), 0.0, 1.0), 1.0)
    return np.where(speed <= STILL, 0.0, np.where(speed >= env[-1] * (1 - 1e-9), 1.0, f))


def _command(machine: ValveMap, j: int, target: np.ndarray, margin: float) -> np.ndarray:
    """Machine counts giving the signed valve speeds ``target`` of joint ``j`` (neutral for none)."""
    out = np.full(np.shape(target), float(NEUTRAL))
    for m_sign, m_table in ((1.0, machine.speed_pos[j]), (-1.0, machine.speed_neg[j])):
        same_way = np.sign(m_table[-1]) * np.sign(target) > 0  # this machine direction moves the joint that way
        f = _inverse(m_table, machine.fractions, np.abs(target), margin)
        out = np.where(same_way, NEUTRAL + m_sign * f * NEUTRAL, out)
    return out


def _table(train: ValveMap, machine: ValveMap, j: int, sign: float, margin: float, drift: float,
           hold: float) -> np.ndarray:
    """Machine counts (G,) for training lever fractions GRID in direction ``sign`` of joint ``j``: the training
    speed less the machine's ``drift``; ``hold`` where the training plant does not move."""
    speed = np.interp(GRID, train.fractions, (train.speed_pos if sign > 0 else train.speed_neg)[j])  # signed
    return np.where(np.abs(speed) <= STILL, hold, _command(machine, j, speed - drift, margin))


def valve_only(vm: ValveMap) -> ValveMap:
    """``vm`` less each joint's steady speed at neutral (its first fraction, 0): the speed the valve adds.

    A leak (``leak``, the ``leaky_boom`` plugin) moves the joint whatever the valve does. Left in the map, the
    probed curves start at the drift: the dead zone reads 0 and, against the drift, small speeds are reached only
    past the dead-zone edge, so every small decoded command fell inside the machine's dead zone (campaign 16: the
    shipped reach policy decoded for ``leaky_boom``'s fitted model 0/30 predicted). Exactly ``vm`` without a drift.
    """
    if vm.fractions[0] != 0.0:
        raise ValueError(f'valve_only: the map must be probed from neutral (fraction 0), starts at {vm.fractions[0]}')
    return ValveMap(vm.fractions, vm.speed_pos - vm.speed_pos[:, :1], vm.speed_neg - vm.speed_neg[:, :1])


def machine_decoding(machine_model: str | Path | ValveModel, training_plant: str | Path | ValveModel = TRAINING_PLANT,
                     dead_zone: Sequence[float] | None = None, margin: float = DEAD_ZONE_MARGIN,
                     hold_drift: bool = True) -> MachineDecoding:
    """The decoding for ``machine_model`` (a fitted model YAML or plant) of a policy trained on ``training_plant``.

    ``margin``: the smallest command lands this far past the machine model's dead-zone edge (``DEAD_ZONE_MARGIN``).

    ``hold_drift``: cancel the machine's drift at neutral (a leak, up to ``MAX_DRIFT``) with the valve (the hold
    command without margin: it must give the drift's speed, not more); False leaves the drift to the policy.

    ``dead_zone``: the policy's ``valve_dead_zone``; when given it must agree with the training plant's probed
    dead zones within 0.03 (else the training plant is not the one the policy was trained on: an error).
    """
    m_model, m_name = load_valve_model(machine_model, 'machine_model')
    t_model, t_name = load_valve_model(training_plant, 'training_plant')
    train_raw = ValveMap.probe(t_model, fractions=PROBE_FRACTIONS)
    machine_raw = ValveMap.probe(m_model, fractions=PROBE_FRACTIONS)
    train, machine = valve_only(train_raw), valve_only(machine_raw)
    if dead_zone is not None:
        dz = np.asarray(dead_zone, dtype=np.float64)
        if dz.shape != (N_JOINTS,) or np.any(np.abs(dz - train.dead_zone()) > 0.03):
            raise ValueError(f'machine_model: the policy decodes with dead zones {np.round(dz, 3).tolist()}, the '
                             f'training plant {t_name} has {np.round(train.dead_zone(), 3).tolist()}: give the plant '
                             'the policy was trained on')
    for name, vm in ((m_name, machine), (t_name, train)):
        top = np.maximum(np.abs(vm.speed_pos[:, -1]), np.abs(vm.speed_neg[:, -1]))
        if np.any(top <= STILL):
            still = [JOINT_NAMES[j] for j in np.nonzero(top <= STILL)[0]]
            raise ValueError(f'{name}: joints {still} do not move at full command; not a valve model of this machine')
    if not 0.0 <= margin < 0.2:
        raise ValueError(f'margin: {margin} is not a fraction of full command in [0, 0.2)')
    drift = _drift(machine_raw, train_raw, m_name) if hold_drift else np.zeros(N_JOINTS)
    hold = np.array([_hold(m_model, machine, j, -drift[j]) for j in range(N_JOINTS)])
    pos = np.stack([_table(train, machine, j, 1.0, margin, drift[j], hold[j]) for j in range(N_JOINTS)])
    neg = np.stack([_table(train, machine, j, -1.0, margin, drift[j], hold[j]) for j in range(N_JOINTS)])

    def tops(vm: ValveMap) -> np.ndarray:
        return np.abs(np.stack(vm.full_speed()))

    return MachineDecoding(m_name, t_name, pos, neg, train.dead_zone(), machine.dead_zone(), tops(train),
                           tops(machine), drift, hold)


def _hold(model: ValveModel, machine: ValveMap, j: int, target: float) -> float:
    """Counts giving joint ``j`` the small valve speed ``target`` [rad/s] (neutral for 0), probed finely across the
    dead-zone edge: the decoding's grid puts the edge to a probe step (0.005 of full command, 0.006 rad/s on the
    stick, twice ``leaky_boom``'s drift), and the hold must give the drift's speed, not the first probed one."""
    if target == 0.0:
        return float(NEUTRAL)
    ways = [(s, t) for s, t in ((1.0, machine.speed_pos[j]), (-1.0, machine.speed_neg[j]))
            if np.sign(t[-1]) * np.sign(target) > 0]
    if not ways:
        raise ValueError(f'machine_model: no valve direction moves {JOINT_NAMES[j]} against its drift '
                         f'({-target:+.4f} rad/s): not a valve model of this machine')
    m_sign, table = ways[0]
    k = int(np.argmax(np.abs(table) > STILL))
    fine = np.linspace(machine.fractions[max(k - 1, 0)], machine.fractions[min(k + 2, len(table) - 1)], 121)
    vm = valve_only(ValveMap.probe(model, fractions=np.concatenate([[0.0], fine])))
    env = np.maximum.accumulate(np.abs((vm.speed_pos if m_sign > 0 else vm.speed_neg)[j][1:]))
    z = int(np.nonzero(env <= STILL)[0][-1]) if env[0] <= STILL else 0  # the last probe not yet moving
    env, fine = env[z:], fine[z:]
    keep = np.concatenate([[True], np.diff(env) > 0])
    return float(NEUTRAL + m_sign * np.interp(abs(target), env[keep], fine[keep]) * NEUTRAL)


def _drift(machine: ValveMap, train: ValveMap, name: str) -> np.ndarray:
    """The machine's steady speed at neutral less the training plant's (4,) [rad/s]; over ``MAX_DRIFT`` an error."""
    drift = machine.speed_pos[:, 0] - train.speed_pos[:, 0]
    drift = np.where(np.abs(drift) <= STILL, 0.0, drift)
    fast = [f'{JOINT_NAMES[j]} {drift[j]:+.4f}' for j in np.nonzero(np.abs(drift) > MAX_DRIFT)[0]]
    if fast:
        raise ValueError(f'machine_model {name}: drifts at neutral ({", ".join(fast)} rad/s) faster than the '
                         f'{MAX_DRIFT} rad/s a decoding holds against: a leak to repair, not to decode for')
    return drift


def adapt_runner(runner: Any, decoding: MachineDecoding | None) -> Any:
    """``runner`` (a ``PolicyRunner`` / ``PolicyAverage`` of valve actions) decoding through ``decoding`` from now on
    (in place; returned). None leaves it as it is."""
    if decoding is None:
        return runner
    if runner.config.action_mode != 'valve':
        raise ValueError(f'machine_model: only valve policies decode valve commands; this one outputs '
                         f'{runner.config.action_mode!r} actions')
    runner.normalizer = dataclasses.replace(runner.normalizer, valve_decoder=decoding)
    return runner


__all__ = ['DEAD_ZONE_MARGIN', 'GRID', 'PROBE_FRACTIONS', 'TRAINING_PLANT', 'MachineDecoding', 'adapt_runner',
           'load_valve_model', 'machine_decoding']
