#!/usr/bin/env bash
# Run a command inside the ExACT environment (venv + install space + local-only DDS), e.g.
#   tools/run.sh exact --help
set -eo pipefail
# shellcheck disable=SC1091
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/env.sh"
exec "$@"
