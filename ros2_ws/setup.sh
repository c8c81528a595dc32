#!/usr/bin/env bash
# Idempotent set-up of the workspace: venv with pinned dependencies, then a colcon build of
# msgs/ and src/*. Called by test.sh and run_suite.sh; safe to run again (it only redoes
# what changed). PLANAR_QUAD_ROS_DISTRO=jazzy (default) or kilted chooses the PyPI wheels, each
# distro with its own pins (distros/DISTRO/), venv and build (distro.sh); with a real ROS 2
# install sourced (ROS_DISTRO set and `ros2` on PATH) it uses that ROS instead of the wheels.
#
# Environment: PLANAR_QUAD_ROS_DISTRO, PYTHON (interpreter for the venv, default python3),
# PLANAR_QUAD_VENV (venv path, default ros2_ws/.venv-DISTRO), PLANAR_QUAD_SETUP_VERBOSE=1 to
# show pip and colcon output.
set -euo pipefail
if [[ "${1:-}" == -h || "${1:-}" == --help ]]; then  # the header above, without doing the set-up
    sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "${BASH_SOURCE[0]}"
    exit 0
fi
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(dirname "$WS")"
# shellcheck source=distro.sh
source "$WS/distro.sh"
VENV="$PQ_VENV"
MODE="$PQ_MODE"
PINS="$WS/distros/$PQ_DISTRO"
PY="${PYTHON:-python3}"
LOG="$WS/log/setup"
mkdir -p "$LOG"
exec 9>"$WS/.setup.lock"
flock 9   # one set-up at a time per workspace

say() { printf '[setup] %s\n' "$*"; }
quiet() {  # run "$@" with output to a log; show the log on failure
    local name=$1; shift
    if [[ "${PLANAR_QUAD_SETUP_VERBOSE:-0}" == 1 ]]; then "$@"; return; fi
    if ! "$@" >"$LOG/$name.log" 2>&1; then
        tail -n 60 "$LOG/$name.log" >&2
        say "FAILED: $name (full log: $LOG/$name.log)" >&2
        exit 1
    fi
}


# 1. venv ------------------------------------------------------------------------------
if [[ ! -x "$VENV/bin/python" ]]; then
    say "creating venv $VENV (ROS 2 $PQ_DISTRO, $MODE mode)"
    if [[ $MODE == system ]]; then
        "$PY" -m venv --system-site-packages "$VENV"   # sees the distro's rclpy
    else
        "$PY" -m venv "$VENV"
    fi
fi
# requirements-train.txt (stable-baselines3, gymnasium) is a development/test extra: the
# nodes need torch only, but the test suite retrains a short policy to check reproducibility.
pins="$(cat "$WS"/requirements*.txt; cat "$PINS"/*.txt 2>/dev/null || true)"  # (a real install: no pins)
stamp="$MODE $PQ_DISTRO $("$VENV/bin/python" -V 2>&1) $(printf '%s' "$pins" | sha256sum | cut -c1-16)"
if [[ "$(cat "$VENV/.planar_quad_stamp" 2>/dev/null)" != "$stamp" ]]; then
    say "installing pinned dependencies into $VENV (about a minute on a new machine)"
    quiet pip-upgrade "$VENV/bin/python" -m pip install --upgrade "pip==26.0.1" "setuptools==79.0.1" wheel
    if [[ $MODE == wheels ]]; then
        quiet pip-install "$VENV/bin/python" -m pip install -c "$PINS/constraints.txt" \
            -r "$PINS/requirements-ros-wheels.txt" -r "$WS/requirements.txt" -r "$WS/requirements-train.txt"
    else
        grep -v 'wheels-only' "$WS/requirements.txt" > "$LOG/requirements-system.txt"
        quiet pip-install "$VENV/bin/python" -m pip install -r "$LOG/requirements-system.txt" \
            -r "$WS/requirements-train.txt"
    fi
    echo "$stamp" > "$VENV/.planar_quad_stamp"
else
    say "dependencies up to date ($VENV)"
fi
echo "$MODE" > "$WS/.mode-$PQ_DISTRO"

# 2. colcon build ----------------------------------------------------------------------
# shellcheck disable=SC1091
source "$VENV/bin/activate"
if [[ $MODE == wheels ]]; then
    export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi
say "colcon build of msgs/ and src/ into $PQ_INSTALL (ROS 2 $PQ_DISTRO)"
# A Python package's build copies its modules; one moved or removed in the source would stay
# importable from the last build. Where a package's list of modules changed, its build and
# install folders are made afresh.
for pkg_dir in "$ROOT"/src/*/; do
    pkg=$(basename "$pkg_dir")
    [[ -f "$pkg_dir/setup.cfg" ]] || continue
    modules=$(cd "$pkg_dir" && find . -name '*.py' -not -path '*/__pycache__/*' | LC_ALL=C sort | sha256sum | cut -c1-16)
    stamp_file="$PQ_BUILD/$pkg/.planar_quad_modules"
    if [[ -d "$PQ_BUILD/$pkg" && "$(cat "$stamp_file" 2>/dev/null)" != "$modules" ]]; then
        rm -rf "${PQ_BUILD:?}/$pkg" "${PQ_INSTALL:?}/$pkg"
    fi
    mkdir -p "$PQ_BUILD/$pkg"
    echo "$modules" > "$stamp_file"
done
cd "$WS"
quiet colcon colcon --log-base "$WS/log/colcon-$PQ_DISTRO" build \
    --base-paths "$ROOT/msgs" "$ROOT/src" \
    --build-base "$PQ_BUILD" --install-base "$PQ_INSTALL" \
    --event-handlers console_direct-
say "ready: source ros2_ws/env.sh (ROS 2 $PQ_DISTRO, $MODE)"
