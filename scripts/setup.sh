#!/usr/bin/env bash
# One-time (and idempotent) set-up: virtual environment with the pinned requirements, then the
# colcon build of ros2_ws. A second run with nothing changed takes about a second.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

log() { printf '[setup] %s\n' "$*" >&2; }

# One set-up at a time: two test runs started together must not build the venv or the
# workspace over each other (flock is in util-linux, on every Debian machine).
if [ -z "${INS_SETUP_LOCKED:-}" ] && command -v flock >/dev/null 2>&1; then
    mkdir -p ros2_ws
    export INS_SETUP_LOCKED=1
    exec flock ros2_ws/.setup.lock bash "$0" "$@"
fi
python_bin="${PYTHON:-python3}"

if [ ! -x .venv/bin/python ]; then
    log "creating virtual environment .venv ($($python_bin --version))"
    "$python_bin" -m venv .venv
fi

lock_hash="$(sha256sum requirements.lock | cut -c1-16)"
if [ "$(cat .venv/.requirements-stamp 2>/dev/null)" != "$lock_hash" ]; then
    log "installing pinned requirements (requirements.lock)"
    .venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.lock 2>&1 \
        | grep -v "is ignored: it is neither a file nor a directory" >&2 || true
    # pip's exit status is lost in the pipe above; check the result explicitly.
    .venv/bin/python -c "import rclpy, numpy, nidaqmx, serial, pynmea2, mcap, colcon_core, colcon_bash" \
        || { log "requirements did not install"; exit 1; }
    echo "$lock_hash" > .venv/.requirements-stamp
fi

# The cockpit's browser tests (tests/cockpit) drive Debian's chromium through Playwright:
# Playwright's own browser download needs the internet, Debian's package comes through apt.
if ! command -v chromium >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        log "installing Debian's chromium (browser tests of the cockpit)"
        export DEBIAN_FRONTEND=noninteractive
        { apt-get install -y -qq chromium >/dev/null 2>&1 \
            || { apt-get update -qq && apt-get install -y -qq chromium >/dev/null; }; } \
            || { log "apt-get could not install chromium"; exit 1; }
    else
        log "warning: chromium is missing (the cockpit's browser tests need it): sudo apt-get install chromium"
    fi
fi

# Rebuild the workspace only when a package's files changed.
src_hash="$(find src config interfaces -type f -not -path '*/__pycache__/*' -print0 | sort -z \
            | xargs -0 sha256sum | sha256sum | cut -c1-16)"
# interfaces/ holds the message packages that the PyPI wheels lack (tf2_msgs, for /tf): built
# here with ament_cmake and the rosidl generators of the venv, unless a ROS install on
# AMENT_PREFIX_PATH already has them (then the system's package is used, never shadowed).
base_paths=(../src)
system_tf2=""
IFS=: read -ra ament_prefixes <<< "${AMENT_PREFIX_PATH:-}"
for prefix in "${ament_prefixes[@]}"; do
    case "$prefix" in "$root"/*) continue ;; esac
    [ -f "$prefix/share/tf2_msgs/package.xml" ] && system_tf2="$prefix"
done
if [ -z "$system_tf2" ]; then
    base_paths+=(../interfaces)
    for tool in cmake c++ make; do
        command -v "$tool" >/dev/null 2>&1 \
            || { log "$tool is missing (interfaces/tf2_msgs needs it): apt-get install cmake g++ make"; exit 1; }
    done
else
    log "using the system's tf2_msgs ($system_tf2); interfaces/ is not built"
fi
if [ "$(cat ros2_ws/.build-stamp 2>/dev/null)" != "$src_hash" ] || [ ! -f ros2_ws/install/setup.sh ] \
        || [ ! -f ros2_ws/install/setup.bash ]; then
    log "building ros2_ws with colcon"
    mkdir -p ros2_ws
    (
        cd ros2_ws
        # shellcheck disable=SC1091
        source ../.venv/bin/activate
        # The wheels' CMake packages and ament index live in the venv's prefix.
        export AMENT_PREFIX_PATH="$root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
        export CMAKE_PREFIX_PATH="$root/.venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
        colcon --log-base log build --base-paths "${base_paths[@]}" --symlink-install \
            >build.log 2>&1 \
            || { cat build.log >&2; log "colcon build failed (see ros2_ws/build.log)"; exit 1; }
    )
    # Compile the navigation loop once now (numba writes its cache next to the module), so
    # the first strapdown_node or ins replay does not spend ~30 s compiling while it starts.
    log "compiling the navigation loop (numba cache)"
    # numba invalidates a cached function only when its own file changes, not when a function
    # it calls (righting.py, errors_model.py, ...) does: start from an empty cache.
    rm -f src/ins_nav_core/ins_nav_core/__pycache__/*.nbi src/ins_nav_core/ins_nav_core/__pycache__/*.nbc
    (
        # shellcheck disable=SC1091
        source scripts/env.sh >/dev/null
        python -c "from ins_nav_core.step import warm_up; warm_up()"
    ) || { log "compiling the navigation loop failed"; exit 1; }
    echo "$src_hash" > ros2_ws/.build-stamp
fi

# The `ins` command on the environment's PATH: a wrapper that sets up the environment first.
cat > .venv/bin/ins <<WRAP
#!/usr/bin/env bash
# Generated by scripts/setup.sh: runs the ins command of ros2_ws in the project environment.
source "$root/scripts/env.sh" || exit 1
exec "$root/ros2_ws/install/ins_bringup/lib/ins_bringup/ins" "\$@"
WRAP
chmod +x .venv/bin/ins
log "ready: source scripts/env.sh, or run .venv/bin/ins"
