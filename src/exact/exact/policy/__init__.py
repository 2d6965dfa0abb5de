"""ExACT core: the ACT imitation policy (torch; no ROS).

Modules, one per part (import them directly; this package imports nothing, so ``ensemble`` and ``chunks``
stay usable without torch):

- ``config``: ``PolicyConfig`` (frozen dataclass, YAML via ``exact.config``), ``load_policy_config``.
- ``backbone``: ResNet-18-style CNN + 1x1 projection, ``build_backbone``.
- ``position_encoding``: 2D/1D sine embeddings, ``build_position_encoding``.
- ``transformer``: DETR-style encoder/decoder, ``build_transformer``, ``build_cvae_encoder``.
- ``act``: the ACT model and its loss, ``build_act``, ``build_optimizer``.
- ``normalize``: joint/action statistics (``Normalizer``) and image conversion.
- ``chunks``: action-chunk training targets with padding masks (numpy).
- ``ensemble``: ``TemporalEnsembler`` (numpy).
- ``checkpoint``: ``save_checkpoint`` / ``load_checkpoint`` with input checks.
- ``inference``: ``PolicyRunner`` (model + normaliser + ensembler, one call per control step).
- ``benchmark``: ``python -m exact.policy.benchmark CONFIG`` (parameters, latency, training-step time).
"""
