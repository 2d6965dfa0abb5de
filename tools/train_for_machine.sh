#!/usr/bin/env bash
# A reach policy for one machine, trained on its fitted valve model (issue 13: adapting by training, where
# decoding for the fitted model is not enough): 8 demonstrations of the scripted operator on the machine's fitted
# model (`exact pretest` writes OUT/fitted.yaml; seed 1); with `home` as the third argument also the shipped
# policy's 8 on the home plant (seed 0; the default `none`, the fitted model's alone, measured the better). Then
# the cpu.yaml recipe's 3 members and `exact export` (tools/train_members.sh). Only the fitted model is used,
# never the machine's own plant file.
#   tools/run.sh tools/train_for_machine.sh FITTED.yaml [OUT] [none|home]     # default OUT runs/for_machine
# Then pretest it against the same bags: tools/pretest_campaign.py --policy OUT/export --data OUT/data ...
# Measured on heavy_bucket (docs/pretest.md, campaigns 4 and 5; the shipped policy 43/50): `none` 50/50 on the
# machine, 50/50 predicted; `home` 39/50, predicted exactly, so it was rejected without the machine.
set -euo pipefail
fitted="${1:?usage: train_for_machine.sh FITTED.yaml [OUT] [none|home]}"
out="${2:-runs/for_machine}"
mix="${3:-none}"
[ -f "$fitted" ] || { echo "train_for_machine.sh: no fitted model at $fitted" >&2; exit 2; }
case "$mix" in home|none) ;; *) echo "train_for_machine.sh: the third argument is none or home, not '$mix'" >&2; exit 2;; esac
python -m exact generate --task reach --out "$out/data_fitted" --plant "$fitted" --resolution 96x128 --seed 1 \
  --workers 1 --overwrite
rm -rf "$out/data" && mkdir -p "$out/data"
if [ "$mix" = home ]; then
  python -m exact generate --task reach --out "$out/data_home" --resolution 96x128 --seed 0 --workers 1 --overwrite
  cp -r "$out"/data_home/episode_* "$out/data/"
fi
# One folder with distinct bag names (exact train refuses two bags of one name); the last in sorted order, a
# fitted-model episode, is held out.
for bag in "$out"/data_fitted/episode_*; do cp -r "$bag" "$out/data/episode_fitted_${bag##*episode_}"; done
"$(dirname "$0")/train_members.sh" reach "$out/data" "$out"
