"""Training of the ACT policy: ``dataset`` (bags -> samples, tasks, the held-out split), ``chunks`` (action-chunk
targets, numpy), ``augment`` (image shifts, joint noise), ``train`` (the stages of a run, DDP) and ``cli``
(``exact train``; ``python -m exact.policy.training`` is the same command, for ``torchrun -m``).
Import the modules directly; this package imports nothing, so ``chunks`` stays usable without torch."""
