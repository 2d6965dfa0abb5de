"""The one configuration style: YAML -> frozen dataclasses, errors that name the file and the key."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from exact.config import ConfigError, from_dict, load_dataclass, to_dict, write_yaml


@dataclass(frozen=True)
class Inner:
    gain: float = 1.0
    pair: tuple[int, int] = (1, 2)


@dataclass(frozen=True)
class Outer:
    name: str = 'x'
    rates: tuple[float, ...] = (1.0,)
    inner: Inner = field(default_factory=Inner)
    limit: float | None = None

    def __post_init__(self):
        if self.inner.gain < 0:
            raise ValueError('inner.gain must be >= 0')


def test_round_trip_and_fixed_tuples(tmp_path):
    cfg = Outer(name='a', rates=(0.5, 2.0), inner=Inner(gain=3.0, pair=(7, 8)), limit=1.5)
    write_yaml(tmp_path / 'c.yaml', to_dict(cfg))
    back = load_dataclass(Outer, tmp_path / 'c.yaml')
    assert back == cfg
    assert back.inner.pair == (7, 8) and isinstance(back.inner.pair[0], int)


def test_errors_name_file_and_key(tmp_path):
    (tmp_path / 'bad.yaml').write_text('name: a\ninner: {gian: 2.0}\n')
    with pytest.raises(ConfigError) as err:
        load_dataclass(Outer, tmp_path / 'bad.yaml')
    assert 'bad.yaml' in str(err.value) and 'gian' in str(err.value) and 'inner' in str(err.value)
    with pytest.raises(ConfigError, match=r'inner\.pair\[1\]: expected an integer'):
        from_dict(Outer, {'inner': {'pair': [1, 'x']}}, 'f.yaml')
    with pytest.raises(ConfigError, match='expected 2 values'):
        from_dict(Outer, {'inner': {'pair': [1, 2, 3]}}, 'f.yaml')
    with pytest.raises(ConfigError, match='expected a number'):
        from_dict(Outer, {'rates': [1.0, True]}, 'f.yaml')
    with pytest.raises(ConfigError, match='inner.gain must be >= 0'):
        from_dict(Outer, {'inner': {'gain': -1.0}}, 'f.yaml')
    (tmp_path / 'list.yaml').write_text('- 1\n- 2\n')
    with pytest.raises(ConfigError, match='list.yaml: expected a mapping'):
        load_dataclass(Outer, tmp_path / 'list.yaml')
    with pytest.raises(ConfigError, match='cannot read'):
        load_dataclass(Outer, tmp_path / 'missing.yaml')


def test_optional_and_defaults():
    assert from_dict(Outer, {}) == Outer()
    assert from_dict(Outer, {'limit': None}).limit is None
    assert from_dict(Outer, {'limit': 2}).limit == 2.0
