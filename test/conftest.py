"""Test-wide setup: DDS stays on this machine, each run gets its own domain, logs go to a temp dir."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

# Keep every DDS participant of the test run on loopback and in a domain of its own.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='exact-roslog-'))

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / 'test') not in sys.path:
    sys.path.insert(0, str(ROOT / 'test'))
