#!/usr/bin/env bash
# Regenerate the sample episodes in bags/ (one per task, reduced resolution, all together < 20 MB).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
run=tools/run.sh
$run exact generate --task reach --episodes 1 --seed 2026 --resolution 96x128 --lidar-beams 32x256 --lidar-every 20 \
  --workers 1 --out "$tmp/reach"
$run exact generate --task dig_dump --episodes 1 --seed 2026 --resolution 48x64 --lidar-beams 32x256 --lidar-every 20 \
  --workers 1 --out "$tmp/dig_dump"
$run exact generate --task dig_dump_return --episodes 1 --seed 2026 --resolution 48x64 --lidar-beams 32x256 --lidar-every 20 \
  --workers 1 --out "$tmp/dig_dump_return"
for task in reach dig_dump dig_dump_return; do
  rm -rf "bags/$task"
  mv "$tmp/$task/episode_000" "bags/$task"
  mv "$tmp/$task/generate.json" "bags/$task.generate.json"
  sed -i "s#\"bag\": \"episode_000\"#\"bag\": \"$task\"#" "bags/$task.generate.json"  # the bag's new name
done
du -sh bags/*
