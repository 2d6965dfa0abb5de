"""The workbench loop: two hidden effects found one per round; an effect no built-in has is reported as not
explained, a one-file user effect explains it; the HTML report renders in a real headless browser."""

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from exact.hydraulics import load_model, save_model
from exact.workbench import compare, diagnose, fit_model, load_dataset, write_report
from exact.workbench.scenarios import record, run_rounds

PLUGIN = '''\
"""The boom is slower with the stick stretched out (the arm's weight on a longer lever)."""
import numpy as np

from exact.hydraulics import Effect, Param


class StickReach(Effect):
    """Speed of a joint scaled by 1 + k * cos(stick angle)."""

    stage = 'velocity'
    uses_position = True
    params = (Param('k', 0.0, -0.9, 0.9, unit='-', doc='relative speed change per cos(stick angle)'),)
    fit_starts = {'k': (-0.4, 0.0, 0.4)}
    fit_joints = ('boom',)

    def apply(self, x, q, payload):
        return x * (1.0 + self.p.k * np.cos(q[..., 2:3]))
'''


def test_two_hidden_effects_are_found_one_per_round(tmp_path):
    found, diags, errors = run_rounds(['delay@boom(delay_s=0.3)', 'dead_zone@boom(width=0.15)'], 7, workdir=tmp_path)
    assert set(found[:2]) == {'delay@boom', 'dead_zone@boom'}, found
    boom = [e[1] for e in errors]
    assert boom[0] > boom[1] > boom[2] and boom[0] / boom[2] > 10, boom
    assert len(diags) == 3 and diags[-1].nothing_missing, diags[-1].format()
    delay = diags[0].joint('boom').candidates
    assert any(c.effect == 'delay' and c.params['delay_s'] == pytest.approx(0.3) for c in delay)


@pytest.fixture(scope='module')
def reach(tmp_path_factory):
    """Bags of the linear plant with a hidden user effect (the boom slowed by the stick reach), the plugin file."""
    root = tmp_path_factory.mktemp('reach')
    plugin = root / 'stick_reach.py'
    plugin.write_text(PLUGIN)
    bags = record(f'paper_linear+{plugin}:StickReach@boom(k=0.4)', 21, root / 'bags')
    return load_dataset(bags), plugin


def test_unknown_effect_is_not_explained_then_a_user_effect_explains_it(reach, tmp_path):
    ds, plugin = reach
    plain = diagnose(ds, 'linear')
    boom = plain.joint('boom')
    assert boom.missing is None and not plain.nothing_missing
    assert boom.not_explained[0]['variable'] == 'angle:stick', boom.not_explained
    assert 'still depends on stick angle' in boom.not_explained[0]['text'] and 'no known effect' in \
        boom.not_explained[0]['text']
    assert 'structure remains that no known effect removes' in plain.format()
    for j in ('swing', 'stick', 'bucket'):
        assert plain.joint(j).missing is None and not plain.joint(j).not_explained

    term = f'{plugin}:StickReach'
    diag = diagnose(ds, 'linear', candidates=[term])
    best = diag.joint('boom').missing
    assert best is not None and best.effect == 'stick_reach' and best.term == f'{term}@boom'
    assert best.params['k'] == pytest.approx(0.4, rel=0.1) and best.factor >= 5
    assert 'angle:stick' in best.removes and not diag.joint('boom').not_explained
    assert diag.suggestion() == f'linear+{term}@boom'

    # fit it, write the YAML elsewhere: it refers to the plugin file relative to itself and loads again
    out = fit_model(diag.suggestion(), ds)
    path = tmp_path / 'models' / 'fitted.yaml'
    path.parent.mkdir()
    save_model(out.model, path)
    text = path.read_text()
    assert re.search(r'plugin: \.\./.*stick_reach\.py:StickReach', text), text
    assert load_model(path) == out.model
    comp = compare(ds, ['linear', str(path)])
    assert comp.evals[1].free_run.rmse[1] * 5 < comp.evals[0].free_run.rmse[1]


def test_report_is_self_contained_and_renders_in_a_headless_browser(reach, tmp_path):
    from browser import open_page

    ds, plugin = reach
    comp = compare(ds, ['paper_linear', 'linear', f'linear+{plugin}:StickReach@boom'])
    diag = diagnose(ds, comp.fits[1].model)
    html_path = write_report(tmp_path / 'report.html', comp, diag)
    html = html_path.read_text()
    assert not re.search(r'(href|src)="(?!data:image/png;base64,)', html)  # nothing external
    assert 'http://' not in html and 'https://' not in html and '<script' not in html
    assert html.count('src="data:image/png;base64,') == 2 + 4  # bar chart, time series, one figure per joint
    page = open_page(html_path)
    assert page.console_errors == [] and page.page_errors == [] and page.failed_requests == []
    assert page.images == page.images_loaded == 6
    assert len(page.screenshot) > 20_000 and page.screenshot[:8] == b'\x89PNG\r\n\x1a\n'
    shot = cv2.imdecode(np.frombuffer(page.screenshot, np.uint8), cv2.IMREAD_COLOR)
    assert shot is not None and shot.shape[0] > 2000 and shot.std() > 10  # tall, not blank
    for text in ('Models against the measurements', 'Diagnosis of', 'not explained', 'stick angle', 'boom'):
        assert text in page.text


def test_the_pretest_fit_takes_a_user_effect_as_candidate(reach, tmp_path):
    """``exact pretest --candidate``: the auto rounds' diagnosis tries a user effect too and the fitted machine
    model keeps it (without it the boom stays not explained: the test above); a term that names no file is
    refused."""
    from exact.config import ConfigError
    from exact.policy.pretest.pretest import AUTO, PretestConfig, fit_machine

    ds, plugin = reach
    term = f'{plugin}:StickReach'
    path, history = fit_machine(ds, AUTO, 1, tmp_path, candidates=(term,))
    assert 'StickReach' in path.read_text() and 'type: leak' not in path.read_text()
    assert history[0]['suggestion'] == f'{tmp_path / "round0.yaml"}+{term}@boom' and history[1]['kept'], history
    # last, the kept structure with the joint sensors' noise (std from the residual), the motion as it was fitted
    import yaml

    assert history[-1]['step'] == 'sensor noise' and history[-1]['spec'] == history[1]['spec'] + '+noise'
    kept, final = (yaml.safe_load(Path(h['file']).read_text()) for h in (history[1], history[-1]))
    noise = [e for e in final['effects'] if e.get('type') == 'noise']
    motion = [e for e in final['effects'] if e.get('type') != 'noise']
    assert final['base'] == kept['base'] and motion == kept['effects']
    assert len(noise) == 1 and all(0.0 < j['std'] < 0.005 for j in noise[0]['joints'].values()), noise
    assert yaml.safe_load(path.read_text()) == final
    with pytest.raises(ConfigError, match='nowhere.py'):
        PretestConfig(candidates=('nowhere.py:Stiction',))
    with pytest.raises(ValueError, match='only the'):
        PretestConfig(model='linear', candidates=(term,))
