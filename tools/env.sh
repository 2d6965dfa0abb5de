# Source this file (bash) to work in the ExACT environment: the project venv, the colcon install
# space and a DDS configuration that never leaves this machine.
#   source tools/env.sh
_exact_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$_exact_root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$_exact_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# colcon's setup scripts reference unset variables: relax nounset while sourcing
_exact_nounset=$(set -o | awk '$1=="nounset"{print $2}'); set +u
# shellcheck disable=SC1091
source "$_exact_root/install/local_setup.bash"
[ "$_exact_nounset" = on ] && set -u
# DDS stays on this machine: discovery on loopback only, and a domain of our own unless one is set.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export ROS_LOG_DIR="${ROS_LOG_DIR:-$_exact_root/log/ros}"
export EXACT_ROOT="$_exact_root"
# the `exact` command line (console script of the core package)
export PATH="$_exact_root/install/exact/lib/exact:$PATH"
unset _exact_root _exact_nounset
