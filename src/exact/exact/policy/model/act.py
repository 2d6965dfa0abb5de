"""ACT model (Zhao et al. 2023) for ExACT: CVAE encoder, observation encoder, DETR-style action decoder.

Token sequence of the observation encoder: [latent z, joint state, image tokens of every stream]. Image tokens
carry a 2D sine position embedding (the same grid for every stream) plus a learned per-stream embedding, so the
transformer can tell the front camera from the dig and dump elevation maps (the original ACT has no such
embedding; it matters once RGB images and elevation maps are mixed). The latent and state tokens have learned
position embeddings. One ResNet backbone is shared by all streams (as in ACT and LeRobot), run once over
B * streams images.

CVAE encoder: [CLS, joints, action chunk] with a fixed 1D sine position embedding; padded chunk steps are
masked as keys (key_padding_mask) and zeroed beforehand, so their values influence nothing. The CLS output
gives mu and log-variance of z (``latent_dim``). Training samples z = mu + sigma * eps; eval mode with actions
(validation) uses z = mu; inference (no actions) uses z = 0, the prior mean.

Decoder layers, a deliberate decision: the original ACT builds 7 decoder layers but feeds only the FIRST
layer's (normed) output to the action head, so the other 6 are parameters without effect on the actions;
LeRobot defaults to 1 layer to match that computation. Here every configured decoder layer is used, in order,
and the head reads the output of the last one (after the final LayerNorm). Both shipped configurations use
``decoder_layers: 1``: for ``paper.yaml`` that is exactly the computation the published ACT (and so, as far as
the paper tells, ExACT) performed, without 6 dead layers; ``cpu.yaml`` uses 1 for speed. Setting more layers
gives a genuinely deeper decoder.

Loss: L1 over the chunk, masked by padding and divided by the number of VALID elements (a mean over all
elements would underweight the ends of episodes, where chunks are padded), plus ``kl_weight`` times the KL
divergence to N(0, I), summed over latent dimensions and averaged over the batch (as in ACT).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from exact.policy.config import PolicyConfig
from exact.policy.model.backbone import Backbone, build_backbone
from exact.policy.model.position_encoding import SinePositionEmbedding2d, build_position_encoding, sinusoid_table_1d
from exact.policy.model.transformer import Transformer, TransformerEncoder, build_cvae_encoder, build_transformer


@dataclass
class ACTOutput:
    """Model output: normalised actions and the CVAE posterior (None without actions or with use_vae off)."""

    actions: torch.Tensor  # (B, K, A) normalised
    mu: torch.Tensor | None  # (B, L)
    logvar: torch.Tensor | None  # (B, L)


class ACT(nn.Module):
    """Action Chunking with Transformers over joints and several image streams.

    Inputs are normalised (see ``exact.policy.normalize``): state (B, state_input_dim), images (B, N, 3, H, W) in the
    order of ``config.image_streams``, actions (B, K, action_dim), action_is_pad (B, K) bool, True = padded.
    """

    def __init__(self, config: PolicyConfig, backbone: Backbone, position_encoding: SinePositionEmbedding2d,
                 transformer: Transformer, cvae_encoder: TransformerEncoder | None) -> None:
        super().__init__()
        self.config = config
        dim = config.hidden_dim
        self.backbone = backbone
        self.position_encoding = position_encoding
        self.transformer = transformer
        self.state_proj = nn.Linear(config.state_input_dim, dim)
        self.latent_proj = nn.Linear(config.latent_dim, dim)
        self.extra_pos = nn.Embedding(2, dim)  # latent and state tokens
        self.stream_embed = nn.Embedding(config.num_streams, dim)  # camera identity
        self.query_embed = nn.Embedding(config.chunk_size, dim)  # one learned query per chunk step
        self.action_head = nn.Linear(dim, config.action_dim)
        self.cvae_encoder = cvae_encoder
        if cvae_encoder is not None:
            self.cls_embed = nn.Embedding(1, dim)
            self.cvae_state_proj = nn.Linear(config.state_input_dim, dim)
            self.cvae_action_proj = nn.Linear(config.action_dim, dim)
            self.latent_head = nn.Linear(dim, 2 * config.latent_dim)
            self.register_buffer('cvae_pos', sinusoid_table_1d(2 + config.chunk_size, dim)[None],
                                 persistent=False)  # (1, 2 + K, D)

    # --- parts -------------------------------------------------------------------------------------------

    def encode_latent(self, state: torch.Tensor, actions: torch.Tensor,
                      action_is_pad: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """CVAE posterior of z: state (B, S), actions (B, K, A), pad (B, K) -> mu, logvar (B, L)."""
        if self.cvae_encoder is None:
            raise RuntimeError('encode_latent: this model was built with use_vae false')
        batch = state.shape[0]
        if action_is_pad is None:
            action_is_pad = torch.zeros(actions.shape[:2], dtype=torch.bool, device=actions.device)
        actions = actions.masked_fill(action_is_pad[..., None], 0.0)  # padded values can never leak
        tokens = torch.cat([self.cls_embed.weight[None].expand(batch, -1, -1),  # (B, 1, D)
                            self.cvae_state_proj(state)[:, None],  # (B, 1, D)
                            self.cvae_action_proj(actions)], dim=1)  # (B, K, D) -> (B, 2 + K, D)
        keep = torch.zeros(batch, 2, dtype=torch.bool, device=state.device)
        mask = torch.cat([keep, action_is_pad], dim=1)  # (B, 2 + K), True = ignore
        cls = self.cvae_encoder(tokens, self.cvae_pos, key_padding_mask=mask)[:, 0]  # (B, D)
        mu, logvar = self.latent_head(cls).float().chunk(2, dim=-1)  # (B, L) each
        return mu, logvar

    def image_tokens(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Images (B, N, 3, H, W) -> tokens (B, N*h*w, D) and their position embedding (1, N*h*w, D)."""
        batch, streams = images.shape[:2]
        feats = self.backbone(images.flatten(0, 1))  # (B*N, D, h, w)
        dim, height, width = feats.shape[1:]
        tokens = feats.reshape(batch, streams, dim, height * width).permute(0, 1, 3, 2)  # (B, N, hw, D)
        pos = self.position_encoding(height, width, feats.device).flatten(2).transpose(1, 2)  # (1, hw, D)
        pos = pos[:, None] + self.stream_embed.weight[None, :, None, :]  # (1, N, hw, D)
        return tokens.reshape(batch, streams * height * width, dim), pos.reshape(1, -1, dim)

    # --- forward ------------------------------------------------------------------------------------------

    def forward(self, state: torch.Tensor, images: torch.Tensor, actions: torch.Tensor | None = None,
                action_is_pad: torch.Tensor | None = None) -> ACTOutput:
        """Predict a normalised action chunk (B, K, A); with ``actions`` also the CVAE posterior."""
        self._check_inputs(state, images, actions, action_is_pad)
        batch = state.shape[0]
        mu = logvar = None
        if actions is not None and self.cvae_encoder is not None:
            mu, logvar = self.encode_latent(state, actions, action_is_pad)  # (B, L)
            z = mu + torch.randn_like(mu) * (0.5 * logvar).exp() if self.training else mu
        else:
            z = torch.zeros(batch, self.config.latent_dim, dtype=state.dtype, device=state.device)  # prior mean
        img_tokens, img_pos = self.image_tokens(images)  # (B, N*h*w, D), (1, N*h*w, D)
        first = torch.stack([self.latent_proj(z), self.state_proj(state)], dim=1)  # (B, 2, D)
        src = torch.cat([first.to(img_tokens.dtype), img_tokens], dim=1)  # (B, S, D)
        pos = torch.cat([self.extra_pos.weight[None], img_pos.to(self.extra_pos.weight.dtype)], dim=1)  # (1, S, D)
        hidden = self.transformer(src, pos.to(src.dtype), self.query_embed.weight[None].to(src.dtype))  # (B, K, D)
        return ACTOutput(self.action_head(hidden).float(), mu, logvar)

    @torch.no_grad()
    def predict(self, state: torch.Tensor, images: torch.Tensor) -> torch.Tensor:
        """Inference: z = 0, no gradients -> normalised chunk (B, K, A). Call ``eval()`` first."""
        return self.forward(state, images).actions

    def loss(self, state: torch.Tensor, images: torch.Tensor, actions: torch.Tensor,
             action_is_pad: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Training loss terms, all scalars: 'loss' = reconstruction + kl_weight * 'kl' (0 without the CVAE), the
        reconstruction being 'l1' or 'l2' as ``config.action_loss`` says; 'l1' is always returned (logged)."""
        out = self.forward(state, images, actions, action_is_pad)
        l1 = masked_l1(out.actions, actions, action_is_pad)
        if out.mu is None:
            kl = torch.zeros((), dtype=l1.dtype, device=l1.device)
        else:
            kl = kl_divergence(out.mu, out.logvar)
        terms = {'l1': l1, 'kl': kl}
        if self.config.action_loss == 'l2':
            terms['l2'] = masked_l1(out.actions, actions, action_is_pad, square=True)
        terms['loss'] = terms[self.config.action_loss] + self.config.kl_weight * kl
        return terms

    def set_channels_last(self, enabled: bool) -> None:
        """Run the backbone (weights and inputs) in channels-last memory format, or back to contiguous."""
        fmt = torch.channels_last if enabled else torch.contiguous_format
        self.backbone.to(memory_format=fmt)
        self.backbone.channels_last = enabled

    def _check_inputs(self, state: torch.Tensor, images: torch.Tensor, actions: torch.Tensor | None,
                      action_is_pad: torch.Tensor | None) -> None:
        cfg = self.config
        if state.dim() != 2 or state.shape[1] != cfg.state_input_dim:
            raise ValueError(f'state: expected (B, {cfg.state_input_dim}), got {tuple(state.shape)}')
        want = (state.shape[0], cfg.num_streams, 3, cfg.image_height, cfg.image_width)
        if not images.is_floating_point():
            raise ValueError(f'images: expected normalised floats (exact.policy.normalize.images_to_tensor), '
                             f'got {images.dtype}')
        if tuple(images.shape) != want:
            raise ValueError(f'images: expected (B, N, 3, H, W) = {want} for streams {list(cfg.image_streams)}, '
                             f'got {tuple(images.shape)}')
        if actions is not None:
            want = (state.shape[0], cfg.chunk_size, cfg.action_dim)
            if tuple(actions.shape) != want:
                raise ValueError(f'actions: expected (B, K, A) = {want}, got {tuple(actions.shape)}')
        if action_is_pad is not None:
            want = (state.shape[0], cfg.chunk_size)
            if tuple(action_is_pad.shape) != want or action_is_pad.dtype != torch.bool:
                raise ValueError(f'action_is_pad: expected bool {want}, got {action_is_pad.dtype} '
                                 f'{tuple(action_is_pad.shape)}')


def masked_l1(pred: torch.Tensor, target: torch.Tensor, is_pad: torch.Tensor | None = None,
              square: bool = False) -> torch.Tensor:
    """Mean |pred - target| (``square``: (pred - target)^2) over VALID elements: pred, target (B, K, A), is_pad
    (B, K) True = padded.

    Dividing by the number of valid elements (not B*K*A) keeps the per-element weight independent of how much
    of a chunk is padding, so steps near episode ends count as much as any other.
    """
    err = (pred - target).abs()  # (B, K, A)
    if square:
        err = err * err
    if is_pad is None:
        return err.mean()
    valid = (~is_pad)[..., None].to(err.dtype).expand_as(err)  # (B, K, A)
    err = torch.where(valid > 0, err, torch.zeros_like(err))  # NaN-safe: padded targets never enter
    return err.sum() / valid.sum().clamp_min(1.0)


def kl_divergence(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, exp(logvar)) || N(0, I)): summed over latent dims, averaged over the batch. (B, L) -> ()."""
    return (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(dim=1).mean()


def build_act(config: PolicyConfig, load_backbone_weights: bool = True) -> ACT:
    """ACT model of ``config`` on ``config.device``.

    Random init (seed torch first for reproducibility) except the backbone body when ``config.backbone_weights``
    is set and ``load_backbone_weights`` is True (a checkpoint load passes False: its weights replace all).
    """
    model = ACT(config, build_backbone(config, load_backbone_weights), build_position_encoding(config),
                build_transformer(config), build_cvae_encoder(config) if config.use_vae else None)
    if config.channels_last:
        model.set_channels_last(True)
    return model.to(config.device)


def build_optimizer(model: ACT, config: PolicyConfig | None = None) -> torch.optim.AdamW:
    """AdamW with two groups: backbone at ``backbone_lr`` (or ``lr``) and the rest at ``lr``."""
    config = config or model.config
    backbone = [p for p in model.backbone.parameters() if p.requires_grad]
    ids = {id(p) for p in backbone}
    rest = [p for p in model.parameters() if p.requires_grad and id(p) not in ids]
    backbone_lr = config.lr if config.backbone_lr is None else config.backbone_lr
    return torch.optim.AdamW([{'params': rest, 'lr': config.lr}, {'params': backbone, 'lr': backbone_lr}],
                             lr=config.lr, weight_decay=config.weight_decay)


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
