"""``python -m exact.policy.training`` (and ``torchrun -m exact.policy.training``): the ``exact train`` command."""

import sys

from exact.policy.training.cli import main

sys.exit(main())
