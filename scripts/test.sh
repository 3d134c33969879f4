#!/usr/bin/env bash
# The test command (README, CI): set up, then lint (ruff), types (mypy) and pytest.
# Extra arguments go to pytest, e.g. bash scripts/test.sh -k gps -x
#   --stress N (first argument): after lint and types, run pytest N times in a row with a busy
#   process (one core of Python arithmetic) beside it, started and ended by its PID; the exit
#   code is that of the first failing run (0 if all N passed). E.g.
#   bash scripts/test.sh --stress 5 tests/bag
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
stress=0
if [ "${1:-}" = "--stress" ]; then
    stress="${2:-}"
    if ! [[ "$stress" =~ ^[1-9][0-9]*$ ]]; then
        echo "scripts/test.sh: --stress needs a number of runs (e.g. --stress 5)" >&2
        exit 2
    fi
    shift 2
fi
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
if [ "$stress" = 0 ]; then
    echo "[test] pytest"
    python -m pytest "$@"
    exit $?
fi
python -c 'while True: pass' &
busy=$!
trap 'kill "$busy" 2>/dev/null || true; wait "$busy" 2>/dev/null || true' EXIT
echo "[test] stress: $stress runs of pytest beside a busy process (PID $busy)"
first_failure=0
passed=0
for run in $(seq 1 "$stress"); do
    echo "[test] pytest, stress run $run/$stress"
    rc=0
    python -m pytest "$@" || rc=$?
    if [ "$rc" = 0 ]; then
        passed=$((passed + 1))
    elif [ "$first_failure" = 0 ]; then
        first_failure=$rc
    fi
done
echo "[test] stress: $passed of $stress runs passed"
exit "$first_failure"
