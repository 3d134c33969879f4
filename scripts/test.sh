#!/usr/bin/env bash
# The test command (README, CI): set up, then lint (ruff), types (mypy) and pytest.
# Extra arguments go to pytest, e.g. bash scripts/test.sh -k gps -x
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# Each test run gets its own DDS domain so parallel runs on one machine never see each other.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
echo "[test] ruff"
ruff check src tests bench
echo "[test] mypy"
mypy
echo "[test] pytest"
python -m pytest "$@"
