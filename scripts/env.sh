# shellcheck shell=bash
# Source this file to get the project's environment in a shell:
#     source scripts/env.sh
# It activates .venv, sources the colcon install space and sets localhost-only DDS discovery
# (unless ROS_AUTOMATIC_DISCOVERY_RANGE is already set). scripts/setup.sh must have run once.
_ins_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -x "$_ins_root/.venv/bin/python" ] || [ ! -f "$_ins_root/ros2_ws/install/setup.sh" ]; then
    echo "scripts/env.sh: the environment is not set up; run: bash scripts/setup.sh" >&2
    return 1 2>/dev/null || exit 1
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# shellcheck disable=SC1091
source "$_ins_root/.venv/bin/activate"
# colcon's setup scripts read unset variables; relax nounset while sourcing them.
_ins_nounset=0; case $- in *u*) _ins_nounset=1; set +u ;; esac
# shellcheck disable=SC1091
source "$_ins_root/ros2_ws/install/setup.sh"
[ "$_ins_nounset" = 1 ] && set -u
unset _ins_nounset
export INS_ROOT="$_ins_root"
unset _ins_root
