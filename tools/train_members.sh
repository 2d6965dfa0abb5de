#!/usr/bin/env bash
# The cpu.yaml recipe's 3 members (seeds 0, 1, 2: what `exact train --members 3` trains one after the other) as
# 3 processes of 1 thread each, then `exact export` of the run with its check against torch on recorded steps.
#   tools/run.sh tools/train_members.sh TASK DATA OUT [EXECUTION]  # OUT/policy/member_0..2, OUT/export, logs
# EXECUTION (e.g. ensemble:m=0.01, the dig tasks' recipe) is stored in the export (exact export --execution).
# Used by tools/train_shipped_policy.sh and tools/train_for_machine.sh.
set -euo pipefail
task="${1:?usage: train_members.sh TASK DATA OUT}"
data="${2:?usage: train_members.sh TASK DATA OUT}"
out="${3:?usage: train_members.sh TASK DATA OUT [EXECUTION]}"
mkdir -p "$out"
pids=()
for i in 0 1 2; do
  python -m exact train --task "$task" --data "$data" --config params/policy/cpu.yaml --members 1 --seed "$i" \
    --threads 1 --no-progress --out "$out/policy/member_$i" > "$out/train_member_$i.log" 2>&1 &
  pids+=($!)
done
failed=0
for i in 0 1 2; do
  wait "${pids[$i]}" || { echo "train_members.sh: member $i failed (see $out/train_member_$i.log)" >&2; failed=1; }
done
[ "$failed" = 0 ] || exit 1
python -m exact export "$out/policy" -o "$out/export" --data "$data" ${4:+--execution "$4"}
