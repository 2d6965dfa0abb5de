"""ExACT core: the valve-model workbench. Compare a valve model with measurements, see where it fails, learn
which physical effect is missing, add it and watch the error fall.

Works on any bags holding ``/excavator/valve_cmd`` and ``/excavator/joint_states`` (the virtual excavator's,
the real machine's), several recordings at once. Command line: ``exact model fit | compare | diagnose |
report | excite`` (``exact.workbench.cli``). The same as a Python API::

    from exact.workbench import load_dataset, fit_model, evaluate, compare, diagnose, write_report
    from exact.hydraulics import save_model

    ds = load_dataset(['bags/sysid'])                  # checked, on the 0.1 s grid, 25 % of episodes held out
    fit = fit_model('linear+delay@boom', ds)           # on ds.view('fit'); FitOutcome: .model, .rmse, .notes
    save_model(fit.model, 'fitted.yaml')               # what the virtual excavator / simulated node loads
    ev = evaluate(fit.model, ds.view('heldout'))       # free-run and one-step scores on the same segments
    comp = compare(ds, ['paper_linear', 'linear', 'fitted.yaml'])   # .format() table, .to_dict() JSON
    diag = diagnose(ds, 'fitted.yaml')                 # .joint('boom').missing, .not_explained, .suggestion()
    write_report('report.html', comp, diag)            # one self-contained HTML page

Modules, each using only those before it: ``data`` (reading and checking bags, the fit/held-out split, and
``SegmentSet``, the segments every fit, score and residual analysis takes: ``Dataset.view('fit' | 'heldout'
| 'all')``, made once per dataset), ``spec`` (model specs such as ``linear+dead_zone@boom``), ``candidates``
(how each effect is fitted), ``fitting`` (one-step fits on the one fitting engine,
``exact.hydraulics.fit.least_squares``), ``metrics`` (free run, one step, ``compare``), ``analysis``
(residual tests and correlations), ``diagnosis`` (``diagnose``), ``htmlreport`` (the HTML report),
``excitation`` (identification sessions on the virtual excavator), ``cli``.

Adding a physical effect (a plugin): one file, nothing in the workbench changes
--------------------------------------------------------------------------------
An effect is an ``exact.hydraulics.Effect`` subclass (the full rules are in ``exact.hydraulics``' docstring).
The workbench fits it, compares it and tries it as a diagnosis candidate from the class alone; the
``fit_*`` attributes are optional hints (``exact.workbench.candidates``)::

    # stick_reach.py: the boom is slower with the stick stretched out (longer lever of the arm's weight)
    import numpy as np

    from exact.hydraulics import Effect, Param


    class StickReach(Effect):
        '''Speed of a joint scaled by 1 + k * cos(stick angle).'''

        stage = 'velocity'           # acts on the joint velocity [rad/s] after the Eq. 1 line
        uses_position = True         # reads the joint angles q
        params = (Param('k', 0.0, -0.9, 0.9, unit='-', doc='relative speed change per cos(stick angle)'),)
        fit_starts = {'k': (-0.4, 0.0, 0.4)}     # optional: start values the fit tries
        fit_joints = ('boom',)                   # optional: joints it may act on (default: all)

        def apply(self, x, q, payload):
            # x, q: (..., 4) in joint order (swing, boom, stick, bucket); self.p.k: (4,), one per joint
            return x * (1.0 + self.p.k * np.cos(q[..., 2:3]))

Then ``exact model diagnose bags --model fitted.yaml --candidate stick_reach.py:StickReach`` ranks it among
the built-in candidates, ``exact model fit bags --model 'fitted.yaml+stick_reach.py:StickReach@boom' -o
next.yaml`` fits it (the YAML refers to the file relative to itself) and ``compare`` shows the error fall.
Decorating the class with ``@register_effect`` (and a ``type_name``) makes it a candidate of every diagnosis
once its module is imported.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    'DataWarning': 'data', 'Dataset': 'data', 'LoadOptions': 'data', 'Segment': 'data', 'load_bag': 'data',
    'load_dataset': 'data', 'dataset_from_arrays': 'data', 'SegmentSet': 'data',
    'ModelSpec': 'spec', 'parse_spec': 'spec',
    'Candidate': 'candidates', 'candidate_for': 'candidates', 'registered_candidates': 'candidates',
    'FitError': 'fitting', 'FitOutcome': 'fitting', 'fit_model': 'fitting',
    'Comparison': 'metrics', 'Evaluation': 'metrics', 'Metrics': 'metrics', 'compare': 'metrics',
    'evaluate': 'metrics', 'free_run': 'metrics',
    'AnalysisConfig': 'analysis', 'analyse': 'analysis',
    'CandidateResult': 'diagnosis', 'Diagnosis': 'diagnosis', 'DiagnoseConfig': 'diagnosis', 'diagnose': 'diagnosis',
    'render_report': 'htmlreport', 'report': 'htmlreport', 'write_report': 'htmlreport',
    'ExcitationConfig': 'excitation', 'excite': 'excitation',
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    """Lazy exports: ``exact model --help`` does not import numpy, scipy or the bag reader."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f'module exact.workbench has no attribute {name!r}')
    return getattr(importlib.import_module(f'exact.workbench.{module}'), name)
