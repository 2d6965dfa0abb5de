"""PolicyConfig: the shipped parameter files, the checks, the YAML round trip."""

from pathlib import Path

import pytest

from exact.config import ConfigError
from exact.policy.config import PolicyConfig, load_policy_config, save_policy_config

PARAMS = Path(__file__).resolve().parents[2] / 'params' / 'policy'


def test_paper_file_matches_table_ii_and_act_sizes():
    cfg = load_policy_config(PARAMS / 'paper.yaml')
    assert (cfg.kl_weight, cfg.chunk_size, cfg.training_steps, cfg.lr) == (10.0, 30, 30000, 1e-5)
    assert (cfg.image_height, cfg.image_width) == (480, 640)
    assert (cfg.hidden_dim, cfg.num_heads, cfg.ff_dim) == (512, 8, 3200)
    assert (cfg.encoder_layers, cfg.cvae_encoder_layers, cfg.latent_dim) == (4, 4, 32)
    assert cfg.backbone_base_width == 64 and cfg.backbone_blocks == (2, 2, 2, 2)
    assert cfg.tokens_per_stream == 300


def test_cpu_file_is_small():
    cfg = load_policy_config(PARAMS / 'cpu.yaml')
    assert cfg.image_height * cfg.image_width <= 120 * 160
    assert 128 <= cfg.hidden_dim <= 256 and 16 <= cfg.backbone_base_width <= 32
    assert cfg.device == 'cpu' and cfg.chunk_size == 30 and cfg.kl_weight == 10.0


def test_every_field_is_set_in_both_files():
    import yaml

    names = set(PolicyConfig.__dataclass_fields__)
    for name in ('paper.yaml', 'cpu.yaml'):
        assert set(yaml.safe_load((PARAMS / name).read_text())) == names, name


@pytest.mark.parametrize('changes, field', [
    ({'image_streams': ('camera', 'lidar')}, 'image_streams'),
    ({'image_streams': ('camera', 'camera')}, 'image_streams'),
    ({'image_streams': ()}, 'image_streams'),
    ({'image_height': 16}, 'image_height'),
    ({'action_mode': 'torque'}, 'action_mode'),
    ({'hidden_dim': 66, 'num_heads': 2}, 'hidden_dim'),
    ({'hidden_dim': 64, 'num_heads': 3}, 'hidden_dim'),
    ({'backbone_norm': 'frozen_batch'}, 'backbone_norm'),
    ({'backbone_base_width': 20, 'norm_groups': 8}, 'norm_groups'),
    ({'dropout': 1.0}, 'dropout'),
    ({'temporal_ensemble_mode': 'average'}, 'temporal_ensemble_mode'),
    ({'inference_autocast': 'float16'}, 'inference_autocast'),
    ({'decoder_layers': 0}, 'decoder_layers'),
])
def test_checks_name_the_field(changes, field):
    with pytest.raises(ValueError, match=field):
        PolicyConfig(**changes)


def test_yaml_round_trip_and_errors_name_the_file(tmp_path):
    cfg = PolicyConfig(image_streams=('camera', 'dig', 'dump'), action_mode='joint', hidden_dim=64, num_heads=4)
    path = tmp_path / 'policy.yaml'
    save_policy_config(path, cfg)
    assert load_policy_config(path) == cfg
    path.write_text(path.read_text().replace('chunk_size:', 'chunk_sise:'))
    with pytest.raises(ConfigError, match=r'policy\.yaml.*chunk_sise'):
        load_policy_config(path)
    path.write_text('image_streams: [camera, sonar]\n')
    with pytest.raises(ConfigError, match=r'policy\.yaml.*sonar'):
        load_policy_config(path)
