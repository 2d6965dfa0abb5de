"""Example user effect for the workbench walkthrough: the boom is slower with the stick stretched out.

With the stick extended the arm's weight acts on a longer lever about the boom foot, the boom cylinder's
load pressure rises towards the relief setting and less flow reaches it. No built-in effect has this (the
``geometry`` effect depends on the joint's own angle only), so a diagnosis reports the boom residual's
dependence on the stick angle as not explained until this effect is offered as a candidate.
"""

import numpy as np

from exact.hydraulics import Effect, Param


class StickReach(Effect):
    """Speed of a joint scaled by 1 + k * cos(stick angle): k > 0 faster, k < 0 slower with the stick out."""

    stage = 'velocity'           # acts on the joint velocity [rad/s] after the Eq. 1 line
    uses_position = True         # reads the joint angles q
    params = (Param('k', 0.0, -0.9, 0.9, unit='-', doc='relative speed change per cos(stick angle)'),)
    fit_starts = {'k': (-0.4, 0.0, 0.4)}     # optional: start values the fit tries
    fit_joints = ('boom',)                   # optional: joints it may act on (default: all)

    def apply(self, x, q, payload):
        # x, q: (..., 4) in joint order (swing, boom, stick, bucket); self.p.k: (4,), one value per joint
        return x * (1.0 + self.p.k * np.cos(q[..., 2:3]))
