"""The base of every valve model: the paper's linear valve-to-velocity line (ExACT Eq. 1).

Per joint j the line is ``qd_j = a_j * V_j + b_j`` with the valve command V_j [counts] (neutral 8190) and
the published coefficients (``PAPER_COEFFS``):

    swing   qd = -2.8227e-6 * V + 2.3118e-2
    boom    qd =  1.3736e-6 * V - 1.1250e-2
    stick   qd = -2.4656e-6 * V + 2.0193e-2
    bucket  qd =  5.8151e-6 * V - 4.7625e-2

The unit of qd, and why it is a parameter
-----------------------------------------
The paper gives no unit for qd. Its data are recorded at 10 Hz, and two readings are possible, selected by
``BaseOptions.unit``:

- ``'rad_per_step'`` (the default): qd is the joint-angle change per control step of ``step_s`` = 0.1 s, so
  the velocity is qd / step_s [rad/s]. Full deflection (+-8190 counts) then gives 0.11 (boom), 0.20 (stick),
  0.23 (swing) and 0.48 (bucket) rad/s, the range of a 21.5 t excavator (a CAT 320 swings at ~1.2 rad/s,
  fitted real valves reach 0.4-1.3 rad/s on boom, stick and bucket). A fit of position differences between
  consecutive 10 Hz samples against the valve commands gives exactly this unit.
- ``'rad_per_s'``: the literal reading, qd in rad/s. Full deflection gives 0.011-0.048 rad/s: a full boom
  stroke (~1.8 rad) would take close to three minutes, far slower than any such machine, so this reading is
  implausible; it is kept for reproducing a literal interpretation and for plants written directly in rad/s.

The velocity a model returns is always [rad/s]; only the meaning of a and b changes with the unit.

Neutral
-------
The paper states that the neutral command 8190 gives zero velocity. The rounded published coefficients
miss that by up to 6.7e-7 (bucket: 5.8151e-6 * 8190 - 4.7625e-2), which would make a parked machine drift.
With ``neutral_hold`` (default True) a command exactly at neutral gives exactly zero (a closed-centre
valve at neutral blocks the flow); everywhere else the line is used with the coefficients exactly as
published. a and b both stay free fit parameters (no constraint b = -8190 a is imposed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from exact.config import ConfigError
from exact.constants import CONTROL_PERIOD_S, JOINT_NAMES, NEUTRAL
from exact.hydraulics.effects.base import Effect, Param
from exact.hydraulics.signals import Signals

#: Units the base line may be written in.
UNITS: tuple[str, ...] = ('rad_per_step', 'rad_per_s')

#: ExACT Eq. 1 per joint: (a [unit/count], b [unit]), in the paper's (unstated) unit.
PAPER_COEFFS: dict[str, tuple[float, float]] = {
    'swing': (-2.8227e-6, 2.3118e-2),
    'boom': (1.3736e-6, -1.1250e-2),
    'stick': (-2.4656e-6, 2.0193e-2),
    'bucket': (5.8151e-6, -4.7625e-2),
}


@dataclass(frozen=True)
class BaseOptions:
    """Settings of the base line.

    Attributes:
        unit: Unit of a*V + b: 'rad_per_step' (rad per control step of ``step_s``; velocity = (a V + b) /
            step_s) or 'rad_per_s'. See the module docstring for why the default is 'rad_per_step'.
        step_s: Length of the step the 'rad_per_step' unit refers to [s] (the paper's 10 Hz data: 0.1). It is
            a property of the coefficients, independent of the model's simulation period dt.
        neutral_hold: True: a command exactly at neutral gives exactly zero velocity.
    """

    unit: str = 'rad_per_step'
    step_s: float = CONTROL_PERIOD_S
    neutral_hold: bool = True

    def __post_init__(self) -> None:
        if self.unit not in UNITS:
            raise ValueError(f'unit: {self.unit!r} is not one of {list(UNITS)}')
        if not self.step_s > 0:
            raise ValueError(f'step_s: must be > 0 [s], got {self.step_s}')


class LinearBase(Effect):
    """Eq. 1 line per joint: command deviation d [counts] -> velocity [rad/s]; all four joints required."""

    type_name: ClassVar[str] = 'base'
    stage: ClassVar[str] = 'velocity'  # maps the command stage to the velocity stage; placed by the model
    params: ClassVar[tuple[Param, ...]] = (
        Param('a', None, unit='unit/count', doc='gain: velocity per valve count (unit set by options.unit)'),
        Param('b', None, unit='unit', doc='offset: velocity at V = 0 counts'),
    )
    Options: ClassVar[type] = BaseOptions
    uses_position: ClassVar[bool] = False

    def __init__(self, joints=None, options=None, where: str = 'base') -> None:
        super().__init__(joints=joints, options=options, name='base', where=where)
        missing = [j for j in JOINT_NAMES if j not in self.joints]
        if missing:
            raise ConfigError(f'{where}.joints: the base line needs every joint; missing {missing}')

    def prepare(self) -> None:
        self._per_step = self.options.unit == 'rad_per_step'
        self._step_s = self.options.step_s

    def apply(self, x: np.ndarray, q: np.ndarray, s: Signals) -> np.ndarray:
        v = self.p.a * (x + NEUTRAL) + self.p.b
        if self._per_step:
            v = v / self._step_s
        if self.options.neutral_hold:
            v = np.where(x == 0.0, 0.0, v)
        return v

    def to_config(self) -> dict:
        out = {'unit': self.options.unit, 'step_s': self.options.step_s, 'neutral_hold': self.options.neutral_hold}
        out['joints'] = super().to_config()['joints']
        return out


def paper_base(unit: str = 'rad_per_step', step_s: float = CONTROL_PERIOD_S) -> LinearBase:
    """The base line with the coefficients of ExACT Eq. 1 in ``unit``."""
    return LinearBase(joints={j: {'a': a, 'b': b} for j, (a, b) in PAPER_COEFFS.items()},
                      options=BaseOptions(unit=unit, step_s=step_s))
