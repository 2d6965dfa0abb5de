"""LeakyCylinder: a hydraulic cylinder whose piston seals leak, for the stand-in plant ``leaky_boom.yaml``.

Oil passes the worn piston seal from the loaded side under the weight of the arm, so the joint drifts at a
constant speed whatever the valve does, neutral included (a closed-centre valve blocks the lines, not the
leak). When this stand-in was written no built-in effect of ``exact.hydraulics`` moved a joint at neutral: it
was the example of a machine beyond the library (a plugin, named in the YAML as ``plugin:
leaky_boom.py:LeakyCylinder``), and the workbench's diagnose left its boom "not explained". The library has the
same constant drift now as the built-in ``leak``; the plant keeps the plugin (the example of a plugin machine).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from exact.hydraulics import Effect, Param


class LeakyCylinder(Effect):
    """Constant drift of a joint, added to its velocity after the valve and pump effects [rad/s]."""

    stage: ClassVar[str] = 'velocity'
    uses_position: ClassVar[bool] = False
    params: ClassVar[tuple[Param, ...]] = (
        Param('drift', 0.0, -0.1, 0.1, unit='rad/s', doc='leakage speed of the joint (sign: the way it sinks)'),
    )

    def apply(self, x: np.ndarray, q: np.ndarray, s: object) -> np.ndarray:
        return x + self.p.drift
