#!/usr/bin/env bash
# The main job (until the node suite lands): two real node processes talk over DDS on this machine.
# valve_talker publishes a valve-command sweep at 10 Hz; valve_listener receives 30 of them and prints the
# latency. DDS stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) in a domain of its own.
set -eo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((150 + $$ % 50))}"
# shellcheck disable=SC1091
source "$root/tools/env.sh"
lib="$root/install/exact_ros/lib/exact_ros"
echo "[demo] ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery LOCALHOST; starting valve_talker and valve_listener"
"$lib/valve_talker" --ros-args -p rate:=10.0 &
talker=$!
trap 'kill -TERM $talker 2>/dev/null; wait $talker 2>/dev/null' EXIT
timeout 60 "$lib/valve_listener" --ros-args -p count:=30
