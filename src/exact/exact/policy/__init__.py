"""ExACT core: the ACT imitation policy (torch; no ROS), grouped as its pipeline.

Import the modules directly; this package and its subpackages import nothing, so ``execution`` and
``training.chunks`` stay usable without torch:

- ``config``: ``PolicyConfig`` (frozen dataclass, YAML via ``exact.config``), ``load_policy_config``, ``INPUT_FIELDS``.
- ``features``, ``normalize``: the state vector a policy takes; joint/action statistics (``Normalizer``), images.
- ``model/``: ``act`` (the ACT model and its loss, ``build_act``, ``build_optimizer``), ``backbone`` (ResNet-18-style
  CNN + 1x1 projection), ``transformer`` (DETR-style encoder/decoder, CVAE encoder), ``position_encoding``.
- ``training/``: ``dataset`` (bags -> samples, tasks, the split), ``chunks`` (action-chunk targets, numpy),
  ``augment``, ``train`` (the stages of a run, DDP), ``cli`` (``exact train``; ``python -m exact.policy.training``).
- ``checkpoint``: ``save_checkpoint`` / ``load_checkpoint`` with input checks, ``run_checkpoints``.
- ``execution``: how chunks become actions (numpy): ``TemporalEnsembler``, ``HorizonEnsembler``, ``Execution`` specs;
  the runtime of the ``act_policy`` node and of the evaluation alike.
- ``inference``: ``PolicyRunner`` (model + normaliser + execution, one call per control step), ``PolicyAverage``.
- ``eval/``: ``protocols`` (offline pretest, closed loop), ``metrics``, ``evaluate`` (the stages of an evaluation),
  ``report`` (figures, HTML), ``cli`` (``exact eval``).
- ``benchmark``: ``python -m exact.policy.benchmark CONFIG`` (parameters, latency, training-step time).
"""
