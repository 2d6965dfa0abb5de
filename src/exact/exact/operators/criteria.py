"""Success criteria of the tasks, shared by the scripted operators and the policy evaluation.

- reach: the bucket tip ends within ``REACH_TOLERANCE`` (0.3 m) of the traffic cone's top.
- dig_dump: at least ``DUMP_MIN_VOLUME`` (0.5 m^3) of soil moved into the dump zone per cycle.
- dig_dump_return: dig_dump's criterion, and the bucket tip ends within 0.3 m of the return pose: the dig
  zone's centre, ``RETURN_HEIGHT`` above its original surface (``return_tip``), where the next cycle would start.
  The return pose is the site's, not wherever the episode happened to start: a policy without memory cannot know
  its start pose after a 40 s cycle (nothing it sees shows it), and an operator returning for the next pass aims
  at the dig zone, not at an old pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REACH_TOLERANCE = 0.3  # [m]
RETURN_TOLERANCE = 0.3  # [m]
DUMP_MIN_VOLUME = 0.5  # [m^3] per cycle
RETURN_HEIGHT = 1.2  # [m] above the dig zone's original surface


def return_tip(terrain) -> np.ndarray:
    """(3,) where dig_dump_return brings the bucket tip back to [m]: above the dig zone's centre."""
    dz = terrain.dig_zone
    z = float(terrain.height_at(dz.center_x, dz.center_y, terrain.original)) + RETURN_HEIGHT
    return np.array([dz.center_x, dz.center_y, z])


@dataclass
class Outcome:
    """Result of one episode."""

    task: str
    success: bool
    steps: int
    tip_error: float  #: final tip distance to the task's target [m] (cone top, or start tip); NaN for dig_dump
    dumped: float  #: soil in the dump zone at the end [m^3]
    volume_error: float  #: relative soil-volume change (conservation check)
    detail: str = ''
    margin: float = float('nan')  #: the binding criterion's relative slack (:func:`margin`): >= 0 iff success


def margin(task: str, tip_error: float, dumped: float, cycles: int = 1) -> float:
    """How far an episode's end lies inside (> 0) or outside (< 0) its task's criterion, as a fraction of the
    binding tolerance: reach ``(0.3 - tip_error) / 0.3``; dig_dump ``(dumped - 0.5) / 0.5`` per cycle;
    dig_dump_return the smaller of the two. ``margin >= 0`` exactly when the episode succeeds; a margin near 0
    is an outcome that a small error of a model (or of the machine) can flip."""
    volume = (dumped - DUMP_MIN_VOLUME * cycles) / (DUMP_MIN_VOLUME * cycles)
    if task == 'reach':
        return (REACH_TOLERANCE - tip_error) / REACH_TOLERANCE
    if task == 'dig_dump':
        return volume
    if task == 'dig_dump_return':
        return min(volume, (RETURN_TOLERANCE - tip_error) / RETURN_TOLERANCE)
    raise ValueError(f'unknown task {task!r}')


def evaluate(task: str, sim, start_tip: np.ndarray, steps: int, cycles: int = 1) -> Outcome:
    """Judge the episode that just ended on ``sim`` (a VirtualExcavator)."""
    tip = sim.tip()
    dumped = sim.dumped_volume()
    cone = sim.terrain.cone
    if task == 'reach':
        target = np.array([cone.x, cone.y, sim.terrain.cone_base_z + cone.height])
        err = float(np.linalg.norm(tip - target))
        ok = err <= REACH_TOLERANCE
        detail = f'tip {err:.2f} m from the cone top (<= {REACH_TOLERANCE})'
    elif task == 'dig_dump':
        err = float('nan')
        ok = dumped >= DUMP_MIN_VOLUME * cycles
        detail = f'{dumped:.2f} m^3 in the dump zone (>= {DUMP_MIN_VOLUME * cycles})'
    elif task == 'dig_dump_return':
        err = float(np.linalg.norm(tip - return_tip(sim.terrain)))
        ok = dumped >= DUMP_MIN_VOLUME * cycles and err <= RETURN_TOLERANCE
        detail = (f'{dumped:.2f} m^3 in the dump zone (>= {DUMP_MIN_VOLUME * cycles}), tip {err:.2f} m from the '
                  f'return pose (<= {RETURN_TOLERANCE})')
    else:
        raise ValueError(f'unknown task {task!r}')
    return Outcome(task, bool(ok), steps, err, dumped, sim.volume_error(), detail,
                   margin(task, err, dumped, cycles))
