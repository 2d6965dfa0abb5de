#!/usr/bin/env bash
# Issue 12's attack table at full trial counts (50 /clock trials, 100 flood trials, ...): prints each number.
# Runs on loopback DDS and the python-can virtual bus only (test/conftest.py sets ROS_AUTOMATIC_DISCOVERY_RANGE).
set -euo pipefail
cd "$(dirname "$0")/.."
grep -m1 'model name' /proc/cpuinfo
EXACT_SAFETY_TRIALS="${EXACT_SAFETY_TRIALS:-100}" tools/run.sh python -m pytest -q -s -p no:cacheprovider \
    test/nodes/test_bridge_attacks.py 2>&1 | grep -E 'ms|frames|passed|failed'
