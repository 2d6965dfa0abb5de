#!/usr/bin/env bash
# Smallest real graph: valve_talker publishes a valve-command sweep at 10 Hz; valve_listener, a second process,
# receives 30 of them over DDS and prints the latency. DDS stays on loopback, in a domain of its own.
set -eo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((150 + $$ % 50))}"
# shellcheck disable=SC1091
source "$root/tools/env.sh"
lib="$root/install/exact_ros/lib/exact_ros"
echo "[smoke] ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery LOCALHOST; starting valve_talker and valve_listener"
"$lib/valve_talker" --ros-args -p rate:=10.0 &
talker=$!
trap 'kill -TERM $talker 2>/dev/null; wait $talker 2>/dev/null' EXIT
timeout 60 "$lib/valve_listener" --ros-args -p count:=30
