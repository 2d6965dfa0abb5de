"""The workbench with measured signals (issue 14): oil temperature, pressures, any numeric field, read from real bags,
checked like the other topics, used by models and fits, tested by diagnose; sub-step delays end to end."""

import json
from pathlib import Path

import numpy as np
import pytest
from test_workbench_data import T0, q_at, valve_at, write_bag

from exact.data import bagio, schema
from exact.workbench import cli, compare, diagnose, fit_model, load_dataset
from exact.workbench.data import LoadOptions, SignalSpec, load_bag
from exact.workbench.scenarios import OIL_SIGNAL, OIL_START, record

ROOT = Path(__file__).resolve().parents[2]

OIL = 'oil_temperature=/excavator/oil_temperature:temperature'


def add_topics(path, n=60, temperature=None, pressure=None, engine=None):
    """Rewrite a test bag with a Temperature, FluidPressure and std_msgs/Float64 (no header) stream."""
    ts = bagio.typestore().types
    write_bag(path, n)
    msgs = list(bagio.iter_messages(path))
    with bagio.BagWriter(path, overwrite=True) as bag:
        for m in msgs:
            bag.write_raw(m.topic, m.msgtype, m.raw, m.log_time_ns)
        for k in range(n):
            t = T0 + 0.1 * k
            if temperature is not None:
                bag.write(schema.OIL_TEMPERATURE, bagio.make_temperature(t, temperature(k)))
            if pressure is not None:
                bag.write('/excavator/pump_pressure', ts['sensor_msgs/msg/FluidPressure'](
                    header=bagio.header(t), fluid_pressure=float(pressure(k)), variance=0.0),
                    msgtype='sensor_msgs/msg/FluidPressure')
            if engine is not None:
                bag.write('/excavator/engine_speed', ts['std_msgs/msg/Float64'](data=float(engine(k))),
                          log_time_ns=int(round(t * 1e9)), msgtype='std_msgs/msg/Float64')
    return path


def test_signals_of_three_message_types_are_put_on_the_joint_timeline(tmp_path):
    path = add_topics(tmp_path / 'sig', temperature=lambda k: 20.0 + 0.5 * k, pressure=lambda k: 2e7 + 1e5 * k,
                      engine=lambda k: 1800.0 + k)
    opts = LoadOptions(signals=(SignalSpec.parse(OIL), SignalSpec.parse('pump_pressure=/excavator/pump_pressure'),
                                SignalSpec.parse('engine_rpm=/excavator/engine_speed:data')))
    units = {}
    (seg,) = load_bag(path, opts, [], [], units)
    k = np.arange(60)
    np.testing.assert_allclose(seg.signals['oil_temperature'], 20.0 + 0.5 * k)
    np.testing.assert_allclose(seg.signals['pump_pressure'], 2e7 + 1e5 * k)
    np.testing.assert_allclose(seg.signals['engine_rpm'], 1800.0 + k)
    np.testing.assert_allclose(seg.signals['time'], 0.1 * k, atol=1e-6)  # always there: since the recording's start
    assert units == {'oil_temperature': 'degC', 'pump_pressure': 'Pa', 'engine_rpm': ''}
    ds = load_dataset([path], LoadOptions(signals=opts.signals, holdout=0.0))
    assert ds.signals == ('engine_rpm', 'oil_temperature', 'pump_pressure', 'time')
    assert ds.summary()['signals']['oil_temperature'] == 'degC'
    view = ds.view('all')
    assert set(view.signals) == set(ds.signals) and len(view.signals['oil_temperature']) == view.n


def test_a_missing_or_bad_signal_is_an_error_naming_bag_topic_and_field(tmp_path):
    plain = write_bag(tmp_path / 'plain')
    with pytest.raises(bagio.BagError, match=r"plain \[/excavator/oil_temperature\]: signal 'oil_temperature': topic "
                                             r'missing or empty'):
        load_bag(plain, LoadOptions(signals=(SignalSpec.parse(OIL),)))
    bad = add_topics(tmp_path / 'nan', temperature=lambda k: np.nan if k == 7 else 40.0)
    with pytest.raises(bagio.BagError, match=r"nan \[/excavator/oil_temperature\]: signal 'oil_temperature': 1 "
                                             r"non-finite values of field 'temperature' \(first: message 7"):
        load_bag(bad, LoadOptions(signals=(SignalSpec.parse(OIL),)))
    ok = add_topics(tmp_path / 'ok', temperature=lambda k: 40.0)
    with pytest.raises(bagio.BagError, match=r"field 'celsius' of sensor_msgs/msg/Temperature is not a number"):
        load_bag(ok, LoadOptions(signals=(SignalSpec('oil_temperature', schema.OIL_TEMPERATURE, 'celsius'),)))
    with pytest.raises(bagio.BagError, match=r'JointState has no default field .* name one: --signal x='):
        load_bag(ok, LoadOptions(signals=(SignalSpec('x', schema.JOINT_STATES),)))
    with pytest.raises(ValueError, match='expected NAME=TOPIC'):
        SignalSpec.parse('/excavator/oil_temperature')
    with pytest.raises(ValueError, match="'time' is always there"):
        SignalSpec.parse('time=/clock')
    with pytest.raises(ValueError, match='not a valid signal name'):
        SignalSpec.parse('oil-temp=/excavator/oil_temperature')
    with pytest.raises(ValueError, match=r"\['payload'\] given more than once"):
        LoadOptions(payload_topic='/p', signals=(SignalSpec('payload', '/q'),))


def test_a_signal_sample_older_than_max_gap_drops_the_step_with_a_warning(tmp_path):
    path = add_topics(tmp_path / 'gap', temperature=lambda k: 30.0)
    msgs = [m for m in bagio.iter_messages(path)]
    with bagio.BagWriter(path, overwrite=True) as bag:  # oil temperature missing for 1 s in the middle
        for m in msgs:
            if m.topic == schema.OIL_TEMPERATURE and T0 + 2.0 < m.stamp < T0 + 3.0:
                continue
            bag.write_raw(m.topic, m.msgtype, m.raw, m.log_time_ns)
    warn = []
    segs = load_bag(path, LoadOptions(signals=(SignalSpec.parse(OIL),)), warn)
    assert len(segs) == 2 and sum(len(s) for s in segs) < 60
    assert any('without a oil_temperature value within 0.25 s' in w for w in warn), warn


def test_old_bags_without_the_oil_temperature_still_load():
    old = sorted(p.parent for p in (ROOT / 'bags').rglob('metadata.yaml'))
    assert old and not any(schema.OIL_TEMPERATURE in bagio.bag_topics(b) for b in old)  # recorded before issue 14
    ds = load_dataset(old, LoadOptions(holdout=0.0))
    assert ds.signals == ('time',) and ds.samples() > 100
    with pytest.raises(bagio.BagError, match='oil_temperature'):
        load_dataset(old, LoadOptions(signals=(OIL_SIGNAL,)))


@pytest.fixture(scope='module')
def warmup(tmp_path_factory):
    """A warm-up session (episodes starting at 15..70 degC) of a linear plant whose gains follow the oil."""
    root = tmp_path_factory.mktemp('warmup')
    bags = record('paper_linear+oil_temperature(n=0.3)', 31, root / 'bags', oil_start=OIL_START)
    return bags


def test_diagnose_names_the_oil_temperature_and_adding_the_effect_cuts_the_error(warmup):
    ds = load_dataset(warmup, LoadOptions(signals=(OIL_SIGNAL,)))
    temps = np.concatenate([s.signals['oil_temperature'] for s in ds.segments])
    assert temps.min() == pytest.approx(15.0) and temps.max() > 70.0  # the session warms up over its episodes
    diag = diagnose(ds, 'linear')
    for j in ('swing', 'boom', 'stick', 'bucket'):
        jd = diag.joint(j)
        assert jd.missing is not None and jd.missing.effect == 'oil_temperature', jd.verdict
        assert jd.missing.params['n'] == pytest.approx(0.3, rel=0.1)
        t = jd.residual.test('oil_temperature')
        assert t.significant and t.unit == 'degC' and t.span[0] == pytest.approx(15.0)
    assert 'depends on oil_temperature: measured/model speed ratio' in diag.joint('bucket').missing.evidence
    assert 'over 15-7' in diag.joint('bucket').missing.evidence
    assert diag.suggestion() == 'linear+oil_temperature@swing,boom,stick,bucket'
    comp = compare(ds, ['linear', diag.suggestion()])
    before, after = comp.evals[0].free_run.rmse, comp.evals[1].free_run.rmse
    assert np.all(after < before / 3), (before, after)
    # with only other candidates the dependence is reported as not explained, with the signal's range
    only = diagnose(ds, 'linear', only=['dead_zone'])
    texts = [ne['text'] for ne in only.joint('bucket').not_explained]
    assert any('depends on oil_temperature (measured/model speed ratio' in t and 'degC' in t for t in texts), texts


def test_without_the_signal_the_candidate_is_skipped_and_a_model_needing_it_is_not_fitted(warmup):
    ds = load_dataset(warmup)
    diag = diagnose(ds, 'linear', only=['oil_temperature', 'dead_zone'])
    assert 'oil_temperature' in diag.skipped and '--signal oil_temperature=' in diag.skipped['oil_temperature']
    fit = fit_model('linear+oil_temperature', ds)  # neutral default: evaluated at 50 degC, its n held at 0
    assert all(v == 0.0 for k, v in fit.model.params().items() if k.startswith('oil_temperature.'))
    assert any('no oil_temperature signal' in n for n in fit.notes)


def test_cli_takes_signals_and_names_bad_ones(warmup, capsys):
    rc = cli.main(['diagnose', str(warmup), '--model', 'linear', '--signal', OIL, '--only', 'oil_temperature',
                   '--json'])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out['joints']['boom']['missing']['effect'] == 'oil_temperature'
    assert out['data']['signals'] == {'oil_temperature': 'degC', 'time': 's'}
    rc = cli.main(['fit', str(warmup), '--model', 'linear', '-o', str(warmup.parent / 'x.yaml'), '--signal',
                   'oil_temperature=/excavator/no_such_topic'])
    err = capsys.readouterr().err
    assert rc == 2 and "/excavator/no_such_topic]: signal 'oil_temperature': topic missing" in err


def test_a_sub_step_delay_is_recovered_and_its_model_file_runs_the_simulator(tmp_path):
    bags = record('paper_linear+delay@stick(delay_s=0.35)', 12, tmp_path / 'bags')
    ds = load_dataset(bags)
    fit = fit_model('linear+delay@stick', ds)
    assert fit.model.params()['delay.stick.delay_s'] == pytest.approx(0.35, rel=0.03)
    from exact.hydraulics import save_model
    from exact.sim.excavator import SimConfig, VirtualExcavator

    save_model(fit.model, tmp_path / 'fitted.yaml')
    sim = VirtualExcavator(SimConfig(plant=str(tmp_path / 'fitted.yaml'), resolution=(8, 8)))
    for _ in range(5):
        sim.step(np.full(4, 12000.0))
    assert np.all(np.isfinite(sim.q))


def test_dataset_from_arrays_takes_signals():
    from exact.workbench.data import dataset_from_arrays

    recs = [(np.tile(valve_at(k), (1, 1)).repeat(50, 0), np.array([q_at(0.1 * i) for i in range(50)]))
            for k in range(3)]
    ds = dataset_from_arrays(recs, signals=[{'oil_temperature': np.full(50, 20.0 + k)} for k in range(3)],
                             units={'oil_temperature': 'degC'})
    assert ds.signals == ('oil_temperature', 'time') and ds.units['oil_temperature'] == 'degC'
    with pytest.raises(ValueError, match='signal oil_temperature: expected 50 finite values'):
        dataset_from_arrays(recs, signals=[{'oil_temperature': np.full(49, 1.0)}] * 3)
