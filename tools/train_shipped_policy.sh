#!/usr/bin/env bash
# The shipped reach policy (params/policies/reach_cpu), reproducibly: 8 reach demonstrations from the virtual
# excavator (exact generate, seed 0, 96x128), the cpu.yaml recipe's 3 members (seeds 0, 1, 2: what
# `exact train --members 3` trains one after the other, here as 3 processes of 1 thread each, about 20 min on
# 2 idle cores), then `exact export` of the run with its check against torch on recorded steps.
#   tools/run.sh tools/train_shipped_policy.sh [OUT]        # default runs/ship; copies nothing into params/
# Afterwards: `exact eval --checkpoint OUT/export --data OUT/data --backend onnxruntime` (the README's numbers),
# and copy OUT/export to params/policies/reach_cpu to ship it.
set -euo pipefail
out="${1:-runs/ship}"
python -m exact generate --task reach --out "$out/data" --resolution 96x128 --seed 0 --overwrite
"$(dirname "$0")/train_members.sh" reach "$out/data" "$out"
python -c "from exact.policy.export import write_reference; print(write_reference('$out/export', 'bags/reach'))"
