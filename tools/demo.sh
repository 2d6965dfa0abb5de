#!/usr/bin/env bash
# The main job: the reach task closed loop over DDS and CAN (virtual bus) against the simulated excavator.
# Brings up sim_excavator + can_bridge (one process), camera_preprocessor and act_policy (exact_ros.bringup),
# watches the episode with a progress bar and prints the outcome and the measured latencies.
# Without the shipped policy (params/policies/reach_cpu, an exact export) or with --retrain it first generates 8 demonstrations
# and trains the cpu.yaml recipe (3 members, about 20 minutes on 2 cores). DDS stays on loopback, in a domain of its own.
#   tools/demo.sh [--retrain] [--checkpoint FILE] [--seed S] [--backend onnxruntime|torch]
set -eo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((150 + $$ % 50))}"
# shellcheck disable=SC1091
source "$root/tools/env.sh"
cd "$root"
exec python -m exact_ros.demo "$@"
