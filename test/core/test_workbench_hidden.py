"""Must-show on data with a hidden effect: delay, dead zone, saturation, asymmetry, flow sharing, joint-angle
geometry, a fractional (sub-step) delay, oil-temperature dependence (issue 14) and a cylinder leak; 3 random draws each.

Each draw hides the effect with random parameters in the paper's linear plant, records a random identification
session on the virtual excavator and diagnoses the linear model fitted to it (the workbench is not told).
The hidden effect must be ranked first, cut the held-out free-run RMSE at least 5x and be fitted within 10 %
(exact.workbench.scenarios): here ranked first in all 3 draws and all three criteria in at least 2 of 3 (the
3-draw version of "at least 9 of 10"). The 10-draw sweep with the rates: tools/bench_workbench.py --must-show.
"""

import pytest

from exact.workbench.scenarios import run_draw


@pytest.mark.parametrize('effect', ['delay', 'dead_zone', 'saturation', 'asymmetry', 'flow_sharing', 'geometry',
                                    'fractional_delay', 'oil_temperature', 'leak'])
def test_hidden_effect_is_found_first_cuts_the_error_and_is_fitted(effect, tmp_path):
    results = [run_draw(effect, seed, workdir=tmp_path) for seed in (1000, 1001, 1002)]
    report = '\n'.join(r.line() for r in results)
    # the 3-draw version of ">= 9 of 10": ranked first every time, all three criteria in at least 2 draws
    assert all(r.ranked_first for r in results), report
    assert sum(r.passed for r in results) >= 2, report
    for r in results:
        (hidden,) = r.hidden
        for joint in ('swing', 'boom', 'stick', 'bucket'):
            jd = r.diagnosis.joint(joint)
            if joint in hidden.joints:
                assert jd.missing.effect == hidden.effect and jd.missing.evidence.startswith(joint), report
            else:  # the other joints have nothing missing
                assert jd.missing is None, (joint, jd.verdict, report)
