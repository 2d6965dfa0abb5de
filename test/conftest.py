"""Test-wide setup: DDS stays on this machine, each run gets its own domain, logs go to a temp dir."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import pytest

# Keep every DDS participant of the test run on loopback and in a domain of its own.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='exact-roslog-'))

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / 'test') not in sys.path:
    sys.path.insert(0, str(ROOT / 'test'))


_EXIT_STATUS = pytest.StashKey[int]()


def pytest_sessionfinish(session, exitstatus):
    session.config.stash[_EXIT_STATUS] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Leave as soon as pytest has reported: Fast DDS 2.14 can deadlock destroying the participants a test run
    leaves to interpreter exit (PDP::removeWriterProxyData waiting on a mutex its own intraprocess delivery
    holds; seen once in four clean-clone runs: 793 passed, then the process hung with 183 threads)."""
    status = config.stash.get(_EXIT_STATUS, None)
    if status is None or os.environ.get('EXACT_PYTEST_NORMAL_EXIT'):
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)
