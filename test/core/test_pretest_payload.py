"""The machine's fit in ``exact pretest`` on a machine whose boom slows with load (``heavy_bucket``): the excitation
records the payload the bucket scoops up, the pretest reads it and fits the payload effect, and the fitting engine
does not leave a spool lag at 0 when a delay fitted before it absorbed it. Real bags of 2 min of excitation."""

from __future__ import annotations

import numpy as np
import pytest

from exact.data import bagio, schema
from exact.hydraulics import load_plant
from exact.policy.pretest.pretest import STANDARD_SPEC, load_measurements, standard_spec
from exact.workbench import ExcitationConfig, excite, fit_model
from exact.workbench.data import LoadOptions, load_dataset

TRUTH = load_plant('heavy_bucket')


def _param(model, key: str) -> float:
    return float(model.params()[key])


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """The 120 s session of the pretest campaign (4 x 30 s, seed 0) on ``heavy_bucket``."""
    out = tmp_path_factory.mktemp('heavy') / 'bags'
    excite('heavy_bucket', out, ExcitationConfig(episodes=4, steps=300, seed=0))
    return out


def test_the_excitation_records_the_payload_it_scoops_up(bags):
    paths = bagio.bag_paths(bags)
    loads = []
    for path in paths:
        topics = bagio.bag_topics(path)
        assert topics[schema.PAYLOAD] == (schema.FLOAT64_TYPE, 300), path
        loads.append(max(m.data for m in (b.msg for b in bagio.iter_messages(path, [schema.PAYLOAD]))))
    # the bucket sweeps through the terrain in some episodes and carries the soil (0.8 and 1.0 m^3 here)
    assert max(loads) > 0.5 and min(loads) == 0.0, loads


def test_the_pretest_reads_the_payload_and_fits_its_effect(bags):
    ds = load_measurements([bags])
    assert ds.has_payload
    spec = standard_spec(ds)
    assert spec == STANDARD_SPEC.replace('+flow_sharing', '+payload+flow_sharing')
    fitted = fit_model(spec, ds).model
    # the boom's dead-zone edge, which decides whether the policy's feathered commands move it, within 0.1 point
    assert abs(_param(fitted, 'dead_zone.boom.width') - 0.15) < 1e-3
    assert abs(_param(fitted, 'payload.boom.k_pos') - _param(TRUTH, 'payload.boom.k_pos')) < 0.03
    without = load_dataset([bags], LoadOptions())
    assert not without.has_payload and standard_spec(without) == STANDARD_SPEC


def test_a_delay_fitted_first_does_not_keep_the_lag_at_zero(bags):
    """Without the payload the boom's data are biased; the delay (fitted before the lag, chain order) took
    0.26 s and left the lag at its bound of 0 before the delay check traded one step of delay for lag."""
    fitted = fit_model(STANDARD_SPEC, load_dataset([bags], LoadOptions())).model
    for joint in ('swing', 'boom', 'stick', 'bucket'):
        assert abs(_param(fitted, f'lag.{joint}.tau_s') - _param(TRUTH, f'lag.{joint}.tau_s')) < 0.02, joint
        assert abs(_param(fitted, f'delay.{joint}.delay_s') - _param(TRUTH, f'delay.{joint}.delay_s')) < 0.02, joint
    assert np.isfinite(list(fitted.params().values())).all()
