#!/usr/bin/env bash
# The demo command (README): set up, then `ins demo` on the simulated board and receiver.
# Arguments go to `ins demo`, e.g. bash scripts/demo.sh --scenario drive --duration 60
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
exec ins demo "$@"
