"""``python -m exact`` runs the ``exact`` command line."""

import sys

from exact.cli import main

sys.exit(main())
