#!/usr/bin/env bash
# The shipped policies, reproducibly: demonstrations from the virtual excavator (exact generate, seed 0, 96x128),
# the cpu.yaml recipe's 3 members (seeds 0, 1, 2: what `exact train --members 3` trains one after the other, here
# as 3 processes of 1 thread each), then `exact export` of the run with its check against torch on recorded steps
# and the reference outputs the tests compare with.
#   tools/run.sh tools/train_shipped_policy.sh [OUT] [TASK]   # default runs/ship reach; copies nothing into params/
#     reach             8 demonstrations, the config's execution (m = -0.2)    -> params/policies/reach_cpu
#     dig_dump_return   24 demonstrations, exported with ensemble:m=0.01      -> params/policies/dig_dump_return_cpu
#     dig_dump          48 demonstrations, exported with ensemble:m=0.01      -> params/policies/dig_dump_cpu
#                       (24 did 7/10 on the home plant, 48 did 50/50: docs/pretest.md, campaign 10)
# About 20 min (reach) / 21-27 min (dig_dump_return: 6-10 min of demonstrations, then the 3 members at once,
# 14-16 min) on 2 idle cores (AMD EPYC); dig_dump 59 min on a slower 2-core AMD EPYC (48 demonstrations 24 min,
# the members 34 min, 25 samples/s each).
# Afterwards: `exact eval --checkpoint OUT/export --data OUT/data --backend onnxruntime` (the README's numbers),
# and copy OUT/export to params/policies/TASK_cpu to ship it.
set -euo pipefail
out="${1:-runs/ship}"
task="${2:-reach}"
case "$task" in
  reach) episodes=8; execution=""; workers=1 ;;
  dig_dump_return) episodes=24; execution="ensemble:m=0.01"; workers=2 ;;
  dig_dump) episodes=48; execution="ensemble:m=0.01"; workers=2 ;;
  *) echo "train_shipped_policy.sh: no shipped recipe for task '$task' (reach, dig_dump_return, dig_dump)" >&2; exit 2 ;;
esac
episodes="${EPISODES:-$episodes}"  # EPISODES=N overrides the recipe's number of demonstrations
python -m exact generate --task "$task" --episodes "$episodes" --out "$out/data" --resolution 96x128 --seed 0 \
  --workers "$workers" --overwrite
"$(dirname "$0")/train_members.sh" "$task" "$out/data" "$out" $execution
python -c "from exact.policy.export import write_reference; print(write_reference('$out/export', 'bags/$task'))"
