"""ACT model parts: shapes, padding mask, loss normalisation, KL, backbone weight files, options."""

import numpy as np
import pytest
import torch

from exact.policy.config import PolicyConfig
from exact.policy.model.act import build_act, build_optimizer, count_parameters, kl_divergence, masked_l1
from exact.policy.model.backbone import FrozenBatchNorm2d, ResNetBody, build_backbone, make_norm
from exact.policy.model.position_encoding import SinePositionEmbedding2d, sinusoid_table_1d
from exact.policy.model.transformer import build_cvae_encoder, build_transformer

torch.set_num_threads(1)

H, W, K = 32, 48, 6


def small_config(**changes) -> PolicyConfig:
    base = dict(image_height=H, image_width=W, chunk_size=K, hidden_dim=32, num_heads=4, ff_dim=64,
                encoder_layers=2, decoder_layers=2, cvae_encoder_layers=1, backbone_base_width=8, norm_groups=4,
                dropout=0.0, inference_autocast='none')  # exact numbers: fp32 (auto may time bf16 faster)
    base.update(changes)
    return PolicyConfig(**base)


def batch(cfg: PolicyConfig, b: int = 3, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    state = torch.randn(b, cfg.state_dim, generator=g)
    images = torch.randn(b, cfg.num_streams, 3, cfg.image_height, cfg.image_width, generator=g)
    actions = torch.randn(b, cfg.chunk_size, cfg.action_dim, generator=g)
    return state, images, actions


def test_backbone_shapes_and_stride_32():
    cfg = small_config()
    bb = build_backbone(cfg)
    assert bb.body.out_channels == 64
    assert bb(torch.randn(2, 3, H, W)).shape == (2, 32, 1, 2)
    assert bb(torch.randn(1, 3, 96, 128)).shape == (1, 32, 3, 4)
    assert bb(torch.randn(1, 3, 100, 130)).shape == (1, 32, 4, 5)  # ceil(H/32) x ceil(W/32)
    assert small_config(image_height=100, image_width=130).tokens_per_stream == 20


def test_standard_resnet18_body_has_the_torchvision_parameter_count():
    body = ResNetBody(64, (2, 2, 2, 2), make_norm('batch', 32))
    # torchvision resnet18: 11,689,512 parameters, of which the fc layer has 512 * 1000 + 1000
    assert count_parameters(body) == 11_689_512 - 513_000


def test_position_encodings():
    pos = SinePositionEmbedding2d(32)(3, 4)
    assert pos.shape == (1, 32, 3, 4)
    assert pos.abs().max() <= 1.0
    flat = pos.flatten(2)[0].T  # (12, 32)
    assert torch.cdist(flat, flat).fill_diagonal_(1.0).min() > 1e-3  # every cell distinct
    table = sinusoid_table_1d(8, 16)
    assert table.shape == (8, 16)
    torch.testing.assert_close(table[0], torch.tensor([0.0, 1.0] * 8))


def test_transformer_shapes():
    cfg = small_config()
    tr = build_transformer(cfg)
    src, pos, query = torch.randn(2, 9, 32), torch.randn(1, 9, 32), torch.randn(1, K, 32)
    assert tr(src, pos, query).shape == (2, K, 32)
    assert len(tr.decoder.layers) == 2
    enc = build_cvae_encoder(cfg)
    assert enc(src, pos, torch.zeros(2, 9, dtype=torch.bool)).shape == (2, 9, 32)


@pytest.mark.parametrize('streams', [('camera',), ('camera', 'dig', 'dump')])
def test_full_model_shapes(streams):
    cfg = small_config(image_streams=streams)
    model = build_act(cfg)
    state, images, actions = batch(cfg)
    tokens, pos = model.image_tokens(images)
    assert tokens.shape == (3, len(streams) * 2, 32) and pos.shape == (1, len(streams) * 2, 32)
    out = model(state, images, actions)
    assert out.actions.shape == (3, K, 4) and out.mu.shape == (3, 32) and out.logvar.shape == (3, 32)
    model.eval()
    pred = model.predict(state, images)
    assert pred.shape == (3, K, 4) and not pred.requires_grad
    out = model(state, images)
    assert out.mu is None and out.logvar is None


def test_streams_get_distinct_identity_embeddings():
    cfg = small_config(image_streams=('camera', 'dig'))
    model = build_act(cfg)
    _, pos = model.image_tokens(torch.zeros(1, 2, 3, H, W))
    assert not torch.allclose(pos[0, :2], pos[0, 2:])  # same grid, different stream


def test_padded_actions_change_neither_loss_nor_cvae_output():
    cfg = small_config()
    model = build_act(cfg)
    state, images, actions = batch(cfg)
    pad = torch.zeros(3, K, dtype=torch.bool)
    pad[0, 3:] = True
    pad[2, 1:] = True
    other = actions.clone()
    other[pad] = torch.randn(int(pad.sum()), 4) * 100.0
    other[0, -1, 0] = float('nan')
    for train in (False, True):
        model.train(train)
        torch.manual_seed(5)
        mu1, logvar1 = model.encode_latent(state, actions, pad)
        loss1 = model.loss(state, images, actions, pad)
        torch.manual_seed(5)
        mu2, logvar2 = model.encode_latent(state, other, pad)
        loss2 = model.loss(state, images, other, pad)
        torch.testing.assert_close(mu1, mu2, rtol=0, atol=1e-6)
        torch.testing.assert_close(logvar1, logvar2, rtol=0, atol=1e-6)
        for key in ('loss', 'l1', 'kl'):
            torch.testing.assert_close(loss1[key], loss2[key], rtol=0, atol=1e-6)
    # a valid step does change the CVAE output
    changed = actions.clone()
    changed[0, 0] += 1.0
    assert not torch.allclose(model.encode_latent(state, changed, pad)[0], mu1)


def test_l1_is_normalised_by_valid_elements():
    g = torch.Generator().manual_seed(3)
    pred, target = torch.randn(2, 8, 4, generator=g), torch.randn(2, 8, 4, generator=g)
    pad = torch.zeros(2, 8, dtype=torch.bool)
    pad[:, 4:] = True  # half padding
    # same per-element loss as the unpadded equivalent (the first halves alone)
    torch.testing.assert_close(masked_l1(pred, target, pad), masked_l1(pred[:, :4], target[:, :4]))
    torch.testing.assert_close(masked_l1(pred[:, :4], target[:, :4]), (pred[:, :4] - target[:, :4]).abs().mean())
    # uneven padding: a mean over exactly the valid elements
    pad[0] = False
    valid = (pred - target).abs()[~pad]
    torch.testing.assert_close(masked_l1(pred, target, pad), valid.mean())
    # a mean over all elements (the biased form) would differ
    assert not torch.isclose(masked_l1(pred, target, pad), ((pred - target).abs() * (~pad)[..., None]).mean())


def test_model_loss_uses_masked_l1_and_kl():
    cfg = small_config(kl_weight=10.0)
    model = build_act(cfg).eval()  # eval: z = mu, deterministic
    state, images, actions = batch(cfg)
    pad = torch.zeros(3, K, dtype=torch.bool)
    pad[1, 2:] = True
    terms = model.loss(state, images, actions, pad)
    out = model(state, images, actions, pad)
    torch.testing.assert_close(terms['l1'], (out.actions - actions).abs()[~pad].mean())
    torch.testing.assert_close(terms['kl'], kl_divergence(out.mu, out.logvar))
    torch.testing.assert_close(terms['loss'], terms['l1'] + 10.0 * terms['kl'])


def test_l2_action_loss_is_the_masked_mean_square():
    cfg = small_config(kl_weight=10.0, action_loss='l2')
    model = build_act(cfg).eval()
    state, images, actions = batch(cfg)
    pad = torch.zeros(3, K, dtype=torch.bool)
    pad[2, 1:] = True
    terms = model.loss(state, images, actions, pad)
    out = model(state, images, actions, pad)
    torch.testing.assert_close(terms['l2'], ((out.actions - actions) ** 2)[~pad].mean())
    torch.testing.assert_close(terms['l1'], (out.actions - actions).abs()[~pad].mean())  # still logged
    torch.testing.assert_close(terms['loss'], terms['l2'] + 10.0 * terms['kl'])
    with pytest.raises(ValueError, match='action_loss'):
        small_config(action_loss='huber')


def test_kl_against_torch_distributions():
    mu, logvar = torch.randn(5, 32), torch.randn(5, 32)
    normal = torch.distributions.Normal(mu, (0.5 * logvar).exp())
    prior = torch.distributions.Normal(torch.zeros(5, 32), torch.ones(5, 32))
    expected = torch.distributions.kl_divergence(normal, prior).sum(1).mean()
    torch.testing.assert_close(kl_divergence(mu, logvar), expected)
    assert kl_divergence(torch.zeros(2, 4), torch.zeros(2, 4)).item() == 0.0


def test_without_vae_z_is_zero_and_kl_is_zero():
    cfg = small_config(use_vae=False)
    model = build_act(cfg)
    assert model.cvae_encoder is None and not hasattr(model, 'latent_head')
    state, images, actions = batch(cfg)
    terms = model.loss(state, images, actions)
    assert terms['kl'].item() == 0.0 and terms['loss'].item() == terms['l1'].item()
    model.eval()
    torch.testing.assert_close(model(state, images, actions).actions, model.predict(state, images))


def test_training_samples_z_inference_uses_zero():
    cfg = small_config()
    model = build_act(cfg)
    state, images, actions = batch(cfg)
    with torch.no_grad():
        model.latent_head.bias.fill_(1.0)  # posterior far from 0
        model.train()
        a = model(state, images, actions).actions
        b = model(state, images, actions).actions
        assert not torch.allclose(a, b)  # z sampled
        model.eval()
        with_mu = model(state, images, actions).actions
        prior = model.predict(state, images)
        assert not torch.allclose(with_mu, prior)
        model.latent_head.bias.zero_()
        model.latent_head.weight.zero_()  # mu = 0 now: the posterior mean equals the prior mean
        torch.testing.assert_close(model(state, images, actions).actions, model.predict(state, images))


def test_every_decoder_layer_affects_the_output():
    cfg = small_config(decoder_layers=3)
    model = build_act(cfg).eval()
    state, images, _ = batch(cfg)
    before = model.predict(state, images)
    with torch.no_grad():
        weight = model.transformer.decoder.layers[-1].linear2.weight
        weight.add_(torch.randn(weight.shape, generator=torch.Generator().manual_seed(0)))
    assert (before - model.predict(state, images)).abs().max() > 1e-3


def test_wrong_inputs_give_clear_errors():
    cfg = small_config(image_streams=('camera', 'dig'))
    model = build_act(cfg)
    state, images, actions = batch(cfg)
    with pytest.raises(ValueError, match=r'images: expected .*camera.*dig'):
        model(state, images[:, :1])
    with pytest.raises(ValueError, match='state'):
        model(state[:, :3], images)
    with pytest.raises(ValueError, match='images_to_tensor'):
        model(state, images.to(torch.uint8))
    with pytest.raises(ValueError, match='actions'):
        model(state, images, actions[:, :2])
    with pytest.raises(ValueError, match='action_is_pad'):
        model(state, images, actions, torch.zeros(3, K))


def test_optimizer_groups_and_one_training_step_changes_all_parts():
    cfg = small_config(lr=1e-3, backbone_lr=1e-4)
    model = build_act(cfg)
    opt = build_optimizer(model)
    assert [g['lr'] for g in opt.param_groups] == [1e-3, 1e-4]
    assert sum(len(g['params']) for g in opt.param_groups) == len(list(model.parameters()))
    before = {k: v.clone() for k, v in model.state_dict().items()}
    model.loss(*batch(cfg))['loss'].backward()
    opt.step()
    for name in ('backbone.body.conv1.weight', 'backbone.proj.weight', 'transformer.encoder.layers.0.linear1.weight',
                 'cvae_encoder.layers.0.linear1.weight', 'action_head.weight', 'query_embed.weight'):
        assert not torch.equal(before[name], model.state_dict()[name]), name


def test_backbone_loads_a_local_weight_file(tmp_path):
    cfg = small_config(backbone_norm='batch')
    source = ResNetBody(8, (2, 2, 2, 2), make_norm('batch', 4))
    torch.nn.init.normal_(source.conv1.weight)
    state = dict(source.state_dict())
    state['fc.weight'] = torch.zeros(10, 64)  # a classifier head is ignored
    path = tmp_path / 'resnet.pt'
    torch.save(state, path)
    bb = build_backbone(cfg.replace(backbone_weights=str(path)))
    torch.testing.assert_close(bb.body.conv1.weight, source.conv1.weight)
    # frozen BatchNorm takes the same file (statistics fixed)
    frozen = build_backbone(cfg.replace(backbone_norm='frozen_batch', backbone_weights=str(path)))
    assert isinstance(frozen.body.bn1, FrozenBatchNorm2d)
    assert not any('bn1' in n for n, _ in frozen.body.named_parameters())
    source.eval()
    torch.testing.assert_close(frozen.body(torch.ones(1, 3, H, W)), source(torch.ones(1, 3, H, W)))
    # a file for another width or norm is refused, naming the file
    with pytest.raises(ValueError, match=r'resnet\.pt.*do not fit'):
        build_backbone(cfg.replace(backbone_base_width=16, backbone_weights=str(path)))
    with pytest.raises(ValueError, match=r'resnet\.pt.*unexpected'):
        build_backbone(cfg.replace(backbone_norm='group', backbone_weights=str(path)))
    with pytest.raises(FileNotFoundError, match='missing.pt'):
        build_backbone(cfg.replace(backbone_weights=str(tmp_path / 'missing.pt')))


def test_bf16_autocast_and_channels_last_stay_close_to_fp32():
    cfg = small_config(image_streams=('camera', 'dump'))
    model = build_act(cfg).eval()
    state, images, _ = batch(cfg)
    ref = model.predict(state, images)
    model.set_channels_last(True)
    torch.testing.assert_close(model.predict(state, images), ref, rtol=1e-4, atol=1e-4)
    with torch.autocast('cpu', dtype=torch.bfloat16):
        fast = model.predict(state, images)
    assert fast.dtype == torch.float32
    assert np.abs((fast - ref).numpy()).max() < 0.1 * max(1.0, ref.abs().max().item())
