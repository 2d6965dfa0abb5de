"""What the command lines tell a user: every option of exact generate explained with its default, no RST markup in
the descriptions, exact train's usage naming --config or --resume, and generate.json without machine paths."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from exact import cli
from exact.sim.generate import _relative

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize('command', sorted(cli.COMMANDS))
def test_descriptions_have_no_rst_markup(command):
    parser = cli.build_parser(command)
    sub = next(a for a in parser._actions if a.dest == 'command').choices[command]
    assert sub.description and '``' not in sub.description, sub.description


def test_generate_help_explains_task_seed_and_the_resolution_default(capsys):
    with pytest.raises(SystemExit):
        cli.main(['generate', '--help'])
    text = ' '.join(capsys.readouterr().out.split())
    assert 'what the scripted operator demonstrates' in text and 'seed of the episodes' in text
    assert 'default 480x640' in text


def test_train_usage_says_config_or_resume(capsys):
    with pytest.raises(SystemExit):
        cli.main(['train', '--help'])
    assert '(--config FILE | --resume CKPT)' in capsys.readouterr().out


def test_generate_json_records_bags_relative_to_itself(tmp_path):
    assert _relative(tmp_path / 'out' / 'episode_000', tmp_path / 'out') == 'episode_000'
    for name in ('reach', 'dig_dump', 'dig_dump_return'):
        meta = json.loads((ROOT / 'bags' / f'{name}.generate.json').read_text())
        for e in meta['episodes']:
            assert (ROOT / 'bags' / e['bag']).is_dir(), e['bag']
